"""jaxgrow.transfer: carrying a state from one annulus mesh to another."""

import os

import numpy as np
import pytest

from jaxgrow.check import check_mesh_state
from jaxgrow.mesh import annulus_mesh, banded_annulus_mesh
from jaxgrow.transfer import MeshState, transfer_state

DATA = os.path.join(os.path.dirname(__file__), "data", "crease_ab0.6_32x4.npz")


def _affine(X):
    """x = M X + c with M = s R(φ) + a shear: an affine map, which P1 interpolation
    reproduces exactly."""
    M = np.array([[1.07, 0.05], [-0.03, 0.96]])
    return X @ M.T + np.array([0.01, -0.02])


def _point_segment_distance(p, a, b):
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.sum(ab * ab, axis=-1), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def test_transfer_to_the_same_mesh_is_the_identity():
    m = annulus_mesh(0.6, 32, 4)
    y = np.random.default_rng(0).normal(scale=1e-3, size=m.n_dofs)
    src = MeshState.from_mesh(m, y, 1.1)
    y2 = transfer_state(src, m.nodes, m.inner_nodes, m.outer_nodes)
    assert np.max(np.abs(y2 - y)) < 1e-14


def test_interior_nodes_get_the_p1_map_and_boundary_nodes_lie_on_the_source_polyline():
    coarse = annulus_mesh(0.6, 32, 4)
    fine = annulus_mesh(0.6, 64, 8)
    y_c = (_affine(coarse.nodes) - coarse.nodes).ravel()
    y_f = transfer_state(MeshState.from_mesh(coarse, y_c, 1.0), fine.nodes, fine.inner_nodes,
                         fine.outer_nodes)
    x_f = fine.nodes + y_f.reshape(-1, 2)
    boundary = np.zeros(fine.n_nodes, bool)
    boundary[fine.inner_nodes] = boundary[fine.outer_nodes] = True
    # an affine field is reproduced exactly inside
    assert np.max(np.abs(x_f[~boundary] - _affine(fine.nodes[~boundary]))) < 1e-13
    # each boundary node lies on the deformed source boundary (distance to its polyline ~ 0),
    # at the image of the point where its ray meets the source's reference polygon
    x_c = _affine(coarse.nodes)
    for loop_c, loop_f in ((coarse.inner_nodes, fine.inner_nodes),
                           (coarse.outer_nodes, fine.outer_nodes)):
        a, b = x_c[loop_c], x_c[np.roll(loop_c, -1)]
        d = _point_segment_distance(x_f[loop_f][:, None, :], a[None], b[None]).min(axis=1)
        assert np.max(d) < 1e-13
        # the reference point used is on the chord: radius R cos(π/n) at mid-edge angles
        X_mid = fine.nodes[loop_f[1::2]] * np.cos(np.pi / 32)
        assert np.max(np.abs(x_f[loop_f[1::2]] - _affine(X_mid))) < 1e-13


def test_a_closed_crease_carried_to_finer_meshes_stays_admissible():
    """The shipped state is the 32×4 crease branch of A/B 0.6 at g = 1.2525 (flanks in
    self-contact), written by ``energy_onset(0.6, "crease", 1.3, n_theta=32, n_r=4)``'s
    ``start_state``; carried to finer tensor and banded meshes it must pass the independent
    checker and keep every boundary node inside the wall."""
    src = MeshState.load(DATA)
    assert src.g == pytest.approx(1.2525)
    wall = 1.0
    x_s = src.nodes + src.y.reshape(-1, 2)
    # the source itself: flanks nearly touching (the crease is closed)
    inner = x_s[src.inner_nodes]
    gaps = [np.min(np.linalg.norm(inner[i] - inner[np.abs(np.arange(32) - i) > 2], axis=1))
            for i in range(32)]
    assert min(gaps) < 1e-4  # measured 7.7e-6: within the pair barrier's d̂ (1.2e-3 here)
    for mesh in (annulus_mesh(0.6, 64, 8), annulus_mesh(0.6, 128, 16),
                 banded_annulus_mesh(0.6, 64, 1, 4)):
        y = transfer_state(src, mesh.nodes, mesh.inner_nodes, mesh.outer_nodes)
        res = check_mesh_state(mesh, y, wall)
        assert res.valid, (mesh.n_theta, res)
        x = mesh.nodes + y.reshape(-1, 2)
        assert np.max(np.linalg.norm(x[mesh.outer_nodes], axis=1)) <= np.max(
            np.linalg.norm(x_s[src.outer_nodes], axis=1)) + 1e-15


def test_mesh_state_round_trip_and_bad_files(tmp_path):
    m = annulus_mesh(0.6, 32, 4)
    s = MeshState.from_mesh(m, np.arange(m.n_dofs, dtype=float), 1.125)
    s.save(tmp_path / "s.npz")
    t = MeshState.load(tmp_path / "s.npz")
    assert t.g == 1.125 and np.array_equal(t.y, s.y) and np.array_equal(t.triangles, s.triangles)
    np.savez(tmp_path / "bad.npz", nodes=m.nodes)
    with pytest.raises(ValueError, match="missing"):
        MeshState.load(tmp_path / "bad.npz")
    other = annulus_mesh(0.5, 32, 4)
    with pytest.raises(ValueError, match="inner radii differ"):
        transfer_state(s, other.nodes, other.inner_nodes, other.outer_nodes)
