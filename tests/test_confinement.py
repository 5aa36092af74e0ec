"""Compliant confinement, bonded and frictionless: the near-identity energy against the
standard one, the rigid-body projection, the confined and the sliding mesh, and the FE tube in
an elastic annulus against the closed form of jaxgrow.theory.layered_state and against the
rigid wall."""

import numpy as np
import pytest

from jaxgrow import theory
from jaxgrow.confinement import SEPARATION, Confinement, confined_mesh, sliding_mesh
from jaxgrow.layers import Layers

AB = 0.6


@pytest.fixture(scope="module")
def x64():
    import jax

    jax.config.update("jax_enable_x64", True)


def test_near_identity_energy_equals_the_standard_form(x64):
    """Two formulas of det(G)·W(F·G⁻¹): from F and from D = F − I, on random strains and
    growth (isotropic, anisotropic and none)."""
    import jax.numpy as jnp

    from jaxgrow.material import grown_energy_density, grown_energy_density_near_identity

    rng = np.random.default_rng(0)
    D = jnp.asarray(0.2 * rng.standard_normal((200, 2, 2)))
    ang = rng.uniform(0, 2 * np.pi, 200)
    e_r = jnp.asarray(np.stack([np.cos(ang), np.sin(ang)], 1))
    for g_r, g_t in [(1.0, 1.0), (1.2, 1.2), (1.3, 0.9)]:
        gr, gt = jnp.full(200, g_r), jnp.full(200, g_t)
        w0 = grown_energy_density(jnp.eye(2) + D, gr, gt, e_r, 1.0, 3e4)
        w1 = grown_energy_density_near_identity(D, gr, gt, e_r, 1.0, 3e4)
        assert np.allclose(w1, w0, rtol=1e-9, atol=0)


def test_near_identity_energy_resolves_small_strains(x64):
    """At a strain of 1e-7 the standard form's round-off (~ε·κ) swamps W ≈ μ|D|²; the
    near-identity form matches the small-strain energy μ(|D|² + tr D²)/2 + … to 1e-6."""
    import jax.numpy as jnp

    from jaxgrow.material import grown_energy_density_near_identity

    D = 1e-7 * jnp.asarray([[0.3, 0.8], [-0.2, -0.3]])  # trace-free: W = μ/2 |D + Dᵀ|²/2…
    one = jnp.asarray(1.0)
    w = float(grown_energy_density_near_identity(D, one, one, jnp.asarray([1.0, 0.0]),
                                                 1.0, 3e4))
    eps = 0.5 * (D + D.T)
    small = float(jnp.sum(eps**2))  # μ|ε|² for tr ε = 0 (μ = 1)
    assert w == pytest.approx(small, rel=1e-6)


def test_rigid_projection_removes_translations_and_the_rotation(x64):
    import jax.numpy as jnp

    from jaxgrow.tube.feasibility import project_rigid, rotation_generator

    mesh = confined_mesh(AB, Confinement(1.0, 2.0), 32, 4)
    from jaxgrow.confinement import BondedTube

    tube = BondedTube(mesh, Confinement(1.0, 2.0))
    rng = np.random.default_rng(1)
    y = jnp.asarray(1e-2 * rng.standard_normal(mesh.n_dofs))
    p = jnp.asarray(rng.standard_normal(mesh.n_dofs))
    q = project_rigid(y, p, tube.params, translation=True).reshape(-1, 2)
    assert np.abs(np.asarray(q.sum(axis=0))).max() < 1e-10
    r = rotation_generator(y, tube.params.X).reshape(-1, 2)
    r = r - r.mean(axis=0)
    assert abs(float(jnp.vdot(q, r))) < 1e-10 * float(jnp.linalg.norm(p))


def test_confined_mesh_rings():
    c = Confinement(10.0, 4.0)
    mesh = confined_mesh(AB, c, 64, 8, layers=Layers.inner_layer(AB, 0.2, 10.0))
    R = mesh.layer_radii()
    n_c = c.radial_cells(64)
    assert n_c == int(np.ceil(np.log(4.0) / (2 * np.pi / 64)))
    assert mesh.n_r == 8 + n_c and R[-1] == pytest.approx(4.0) and R[0] == AB
    assert np.allclose(mesh.interface_radii(), [AB + 0.2 * (1 - AB), 1.0], atol=1e-12)
    # geometric rings outside B: constant ratio, square cells (Δr/r = 2π/n_θ within 20 %)
    ratios = R[9:] / R[8:-1]
    assert np.allclose(ratios, ratios[0]) and abs(np.log(ratios[0]) / (2 * np.pi / 64) - 1) < 0.2


@pytest.mark.parametrize("mu, D, bad", [(0.0, 4.0, "μ_c/μ"), (float("nan"), 4.0, "μ_c/μ"),
                                        (1.0, 1.0, "D/B"), (1.0, 0.5, "D/B")])
def test_confinement_refuses_bad_values(mu, D, bad):
    with pytest.raises(ValueError, match=bad):
        Confinement(mu, D)


def _bonded(mu, D, layers=None, n=(64, 8), g=1.15):
    from jaxgrow.confinement import BondedTube

    c = Confinement(mu, D)
    tube = BondedTube(confined_mesh(AB, c, *n, layers=layers), c, layers=layers)
    path = tube.grow(g, dg=0.05)
    assert path.status == "converged", path.message
    return path


@pytest.mark.slow
@pytest.mark.parametrize("layers", [None, Layers.inner_layer(AB, 0.2, 10.0)],
                         ids=["one material", "T0.2 M10"])
def test_fe_inner_radius_in_an_elastic_confinement_against_the_closed_form(x64, layers):
    """μ_c/μ = 1, D = 4, g = 1.15 (64×8 tube): the FE inner radius within 3e-3 of
    theory.layered_state (measured 1.1e-4 and 1.6e-4); the closed form is the path's
    ``inner_radius_theory``, checked here against a direct call."""
    path = _bonded(1.0, 4.0, layers)
    exact = theory.layered_state(1.15, AB, layers, 0.0, 1.0, 4.0).a
    assert path.inner_radius_theory[-1] == pytest.approx(exact, rel=1e-12)
    assert abs(path.inner_radius[-1] / exact - 1) < 3e-3
    # the confinement matters: the rigid wall's inner radius is far from it
    rigid = theory.layered_state(1.15, AB, layers).a
    assert abs(rigid / exact - 1) > 0.02


@pytest.mark.slow
def test_stiff_confinement_recovers_the_rigid_wall(x64):
    """μ_c/μ = 10⁴: the bonded FE inner radius within 0.5 % of the rigid-wall FE on the same
    tube mesh (measured 5e-4 relative) and within 3e-3 of the compliant closed form."""
    from jaxgrow.mesh import annulus_mesh
    from jaxgrow.model import ConfinedTube

    path = _bonded(1e4, 4.0)
    rigid = ConfinedTube(annulus_mesh(AB, 64, 8)).grow(1.15, dg=0.05)
    assert abs(path.inner_radius[-1] / rigid.inner_radius[-1] - 1) < 5e-3
    assert abs(path.inner_radius[-1] / theory.layered_state(1.15, AB, None, 0.0, 1e4, 4.0).a
               - 1) < 3e-3


def _cli(*args):
    import subprocess
    import sys

    return subprocess.run([sys.executable, "-m", "jaxgrow", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("bad, match", [
    (["--confinement", "elastic", "--mu-confinement", "1", "--confinement-outer", "4",
      "--no-self-contact"], "--no-self-contact"),
    (["--confinement", "elastic", "--mu-confinement", "1", "--confinement-outer", "4",
      "--pattern", "crossed"], "--pattern alternating"),
    (["--confinement", "elastic", "--mu-confinement", "1", "--confinement-outer", "1.2",
      "--gap", "0.5"], "--confinement-outer"),
    (["--confinement", "bonded", "--mu-confinement", "1", "--confinement-outer", "4",
      "--gap", "0.1"], "--gap must be 0"),
    (["--confinement", "bonded", "--mu-confinement", "0", "--confinement-outer", "4"],
     "--mu-confinement"),
    (["--confinement", "bonded", "--mu-confinement", "1", "--confinement-outer", "1"],
     "--confinement-outer"),
    (["--confinement", "bonded", "--mu-confinement", "1"], "--confinement-outer"),
    (["--mu-confinement", "1"], "--confinement elastic")])
def test_cli_grow_refuses_bad_confinement_options(tmp_path, bad, match):
    out = tmp_path / "out"
    res = _cli("grow", "--ab", "0.6", "--g-max", "1.1", *bad, "--out", str(out))
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "Warning" not in ln and ln.strip()]
    assert len(lines) == 1 and match in lines[0] and not res.stdout
    assert not out.exists()


def test_cli_grow_bonded_summary(tmp_path):
    """`jaxgrow grow --confinement bonded`: the summary's closed form is the compliant one, the
    FE inner radius within 3e-3 of it, the confinement described; final.vtu has its layer."""
    import json

    out = tmp_path / "run"
    res = _cli("grow", "--ab", "0.6", "--g-max", "1.1", "--steps", "2", "--n-theta", "32",
               "--n-r", "4", "--confinement", "bonded", "--mu-confinement", "2",
               "--confinement-outer", "3", "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["confinement"] == {"kind": "bonded", "mu_relative": 2.0,
                                              "outer": 3.0, "cells": 6}
    exact = theory.layered_state(1.1, AB, None, 0.0, 2.0, 3.0).a
    assert s["inner_radius_theory"][-1] == pytest.approx(exact, rel=1e-12)
    assert abs(s["inner_radius"][-1] / exact - 1) < 3e-3
    assert s["theory"] == {"g_close": None}
    assert "confinement's outer surface" in s["definitions"]["outer_radius"]
    import meshio

    vtu = meshio.read(out / "final.vtu")
    assert set(np.unique(vtu.cell_data["material_layer"][0])) == {0, 1}


def test_bonded_events_have_no_detachment_and_the_reference_lumen(x64):
    """The bonded contact tube's events: the far wall's gap is no detachment, and the lumen's
    closure is measured against πA² (its contact g is 1), as path_events gives them."""
    import math
    import types

    from jaxgrow.confinement import BondedContactTube
    from jaxgrow.tube.events import path_events

    c = Confinement(1e4, 4.0)
    tube = BondedContactTube(confined_mesh(AB, c, 32, 4), c)
    extra = {"min_groove_angle_deg": [150.0, 80.0], "active_inner_contacts": [0, 0],
             "max_wall_gap": [0.0, 3999.0], "lumen_area": [math.pi * AB**2, 0.5]}
    path = types.SimpleNamespace(g=[1.0, 1.1], extra=extra)
    ev, phase = tube.events(path)
    assert ev == {"crease": 1.1, "crease_contact": None, "detach": None, "lumen_closed": None}
    assert phase == "crease"
    assert path_events(path.g, extra, AB)[0]["detach"] == 1.1  # what a wall would call it


# ---------------------------------------------------------------- frictionless (sliding)

def _bodies(mesh):
    """Connected components of the mesh's elements (node sets), by union–find."""
    parent = np.arange(mesh.n_nodes)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for a, b, c in mesh.triangles:
        for u, v in ((a, b), (b, c)):
            parent[find(u)] = find(v)
    roots = np.array([find(i) for i in range(mesh.n_nodes)])
    return [np.flatnonzero(roots == r) for r in np.unique(roots)]


@pytest.mark.parametrize("gap", [0.0, 0.5])
def test_sliding_mesh_has_two_bodies_apart_by_the_gap(gap):
    """The tube (rings 0 … n_r) and the confinement (from Rc = 1 + max(δh, SEPARATION) to D)
    share no element; no element lies between them; a crossed pattern is refused."""
    c = Confinement(1.0, 4.0)
    mesh = sliding_mesh(AB, c, 32, 4, gap=gap)
    R = mesh.layer_radii()
    rc = 1.0 + max(gap * (1 - AB), SEPARATION)
    assert R[4] == 1.0 and R[5] == pytest.approx(rc, abs=1e-15) and R[-1] == pytest.approx(4.0)
    bodies = _bodies(mesh)
    assert [b.size for b in bodies] == [32 * 5, mesh.n_nodes - 32 * 5]
    assert bodies[0].max() == 32 * 5 - 1
    assert not np.any(mesh.element_layer == 4)
    with pytest.raises(ValueError, match="crossed"):
        sliding_mesh(AB, c, 32, 4, pattern="crossed")


def test_a_confinement_of_its_own_cell_count_is_a_second_body_of_the_mesh():
    """confinement_n_theta: the tube's rings as those of the one-count mesh (the same nodes,
    the same random imperfection), the confinement's rings with n + 2 nodes on the same
    radii as the one-count mesh's, the triangles laid out in quads (the per-quad volumetric
    term pairs them). The default count is twice the tube's (CONFINEMENT_REFINEMENT), on the
    same rings, every other node of the confinement's inner ring at a node angle of the
    tube's: the assembly has the tube's 32-fold symmetry."""
    from jaxgrow.confinement import CONFINEMENT_REFINEMENT
    from jaxgrow.energy import pair_triangles
    from jaxgrow.tube.contact import ring_nodes

    c = Confinement(1e4, 4.0)
    same = sliding_mesh(AB, c, 32, 4, confinement_n_theta=32)
    assert same.ring_counts is None  # one tensor-product mesh
    mesh = sliding_mesh(AB, c, 32, 4, confinement_n_theta=34)
    assert CONFINEMENT_REFINEMENT == 2
    default = sliding_mesh(AB, c, 32, 4)
    assert default.ring_counts == (32,) * 5 + (64,) * (c.radial_cells(32) + 1)
    np.testing.assert_array_equal(default.layer_radii(), same.layer_radii())
    t = np.angle(default.nodes[ring_nodes(default, 5)] @ np.array([1, 1j]))
    t0 = np.angle(default.nodes[ring_nodes(default, 4)] @ np.array([1, 1j]))
    np.testing.assert_allclose(np.exp(1j * t[::2]), np.exp(1j * t0), atol=1e-13)
    q = 2 * np.pi / 32
    turned = default.nodes @ np.array([[np.cos(q), -np.sin(q)], [np.sin(q), np.cos(q)]]).T
    nearest = np.min(np.linalg.norm(turned[:, None] - default.nodes[None], axis=2), axis=1)
    assert np.max(nearest) < 1e-12  # a turn by one tube cell maps nodes to nodes
    n_c = c.radial_cells(32)  # the rings of the tube's count
    assert mesh.ring_counts == (32,) * 5 + (34,) * (n_c + 1)
    assert mesh.n_theta == 32 and mesh.interface_rings == (4, 5)
    np.testing.assert_array_equal(mesh.nodes[:160], same.nodes[:160])
    np.testing.assert_array_equal(mesh.with_imperfection(0.01, seed=3).nodes[:160],
                                  same.with_imperfection(0.01, seed=3).nodes[:160])
    for j, R in enumerate(mesh.layer_radii()):
        r = np.linalg.norm(mesh.nodes[ring_nodes(mesh, j)], axis=1)
        np.testing.assert_allclose(r, R, rtol=1e-14)
    assert mesh.layer_radii()[5] == same.layer_radii()[5]
    assert np.all(mesh.element_areas() > 0)
    assert np.sum(mesh.element_areas()) == pytest.approx(
        np.pi * (1 - AB ** 2 + 16 - mesh.layer_radii()[5] ** 2), rel=2e-2)
    quads, _, _ = pair_triangles(mesh.triangles)
    assert len(quads) == 32 * 4 + 34 * n_c
    assert [b.size for b in _bodies(mesh)] == [160, mesh.n_nodes - 160]
    assert np.bincount(mesh.material_layer()).tolist() == [2 * 32 * 4, 0, 2 * 34 * n_c]
    with pytest.raises(ValueError, match="even integer"):
        sliding_mesh(AB, c, 32, 4, confinement_n_theta=33)


def test_a_tube_turned_in_its_confinement_is_the_same_state_to_an_onset(x64):
    """branch_distance with the model's turning_bodies: the tube turned by any angle inside
    its unmoved confinement (and the whole assembly turned too) is at distance 0 (round-off)
    from the unturned state, as a rigid-wall state turned about the centre is; as one body
    it is a distinct state, its outer nodes moved by the turn's chord."""
    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.onset import branch_distance

    c = Confinement(1e4, 4.0)
    tube = ElasticContactTube(sliding_mesh(0.9, c, 32, 4, confinement_n_theta=34), c)
    X = np.asarray(tube.params.X)
    y = np.array(tube.initial_displacement()).reshape(-1, 2)
    y[:tube.n_tube_nodes] *= 1.7  # any state of the tube
    x = X + y

    def turn(p, q):
        return p @ np.array([[np.cos(q), np.sin(q)], [-np.sin(q), np.cos(q)]])

    xt = x.copy()
    xt[:tube.n_tube_nodes] = turn(x[:tube.n_tube_nodes], 0.3)
    xt = turn(xt, -1.1)
    bodies = tube.turning_bodies()
    assert [len(b) for b in bodies] == [160, tube.mesh.n_nodes - 160]
    assert branch_distance(y, xt - X, X, bodies) < 1e-12
    chord = 2 * np.sin(0.15)  # the outer surface (R = 1) turned by 0.3 against the confinement
    assert branch_distance(y, xt - X, X) > 0.3 * chord


@pytest.mark.slow
def test_a_tube_turned_in_its_confinement_keeps_its_energy_when_the_counts_differ(x64):
    """Frictionless contact on a circle: turning the confinement's reference against the
    tube's by half a tube cell must leave the equilibrium energy unchanged (A/B = 0.9, 64×4,
    μ_c/μ = 10⁴, g = 1.1). With one count the polygons interlock (the sliding_mesh doc; on 64
    cells the facets' sagitta exceeds the barrier's reach): the energy changes by more than
    1 %. With the counts n and n + 2 it changes by < 10⁻⁴."""
    import dataclasses

    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.onset import total_energy

    c = Confinement(1e4, 4.0)

    def energy(n_conf, turn):
        mesh = sliding_mesh(0.9, c, 64, 4, confinement_n_theta=n_conf)
        nodes = mesh.nodes.copy()
        q = 0.5 * turn * 2 * np.pi / 64
        rot = np.array([[np.cos(q), np.sin(q)], [-np.sin(q), np.cos(q)]])
        nodes[320:] = nodes[320:] @ rot
        tube = ElasticContactTube(dataclasses.replace(mesh, nodes=nodes), c)
        path = tube.grow(1.1, dg=0.05)
        assert path.status == "converged", path.message
        return total_energy(tube, path.u[-1], 1.1)

    e0, e1 = energy(64, 0), energy(64, 1)
    assert abs(e1 - e0) > 1e-2 * e0, (e0, e1)
    e0, e1 = energy(66, 0), energy(66, 1)
    assert abs(e1 - e0) < 1e-4 * e0, (e0, e1)


@pytest.mark.parametrize("n_conf", [32, 34])
def test_sliding_start_is_out_of_the_barriers_reach(x64, n_conf):
    """With no gap the start state puts every node of the tube's outer surface at least
    2d̂_s inside every edge line of the confinement's polygon, the nearest exactly 2d̂_s
    (for one count, a node Δ inside a vertex is Δ·cos(π/n_θ) from its edges, so the tube is
    shrunk by Δ = 2d̂_s/cos(π/n_θ)), and no contact pair is active in it; with a gap the start
    is the reference state."""
    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.tube.contact import ring_nodes

    c = Confinement(1.0, 4.0)
    tube = ElasticContactTube(sliding_mesh(AB, c, 32, 4, confinement_n_theta=n_conf), c)
    y0 = np.asarray(tube.initial_displacement())
    X = np.asarray(tube.params.X)
    x = X + y0.reshape(-1, 2)
    a = X[ring_nodes(tube.mesh, tube.confinement_ring)]
    e = np.roll(a, -1, axis=0) - a
    normal = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1)[:, None]
    depth = np.sum(a * normal, 1)[None] - x[:tube.n_tube_nodes] @ normal.T
    assert np.min(depth) == pytest.approx(2 * tube.contact_dhat, rel=1e-9)
    if n_conf == 32:
        shrink = 1 - np.linalg.norm(x[:tube.n_tube_nodes], axis=1) / np.linalg.norm(
            X[:tube.n_tube_nodes], axis=1)
        np.testing.assert_allclose(shrink, 2 * tube.contact_dhat / np.cos(np.pi / 32)
                                   - (tube.confinement_radius - 1), rtol=1e-6)
    assert np.min(tube.confinement_gaps(y0)) >= 2 * tube.contact_dhat * (1 - 1e-9)
    assert tube.contact_record(y0, tube.build_contact(y0))["active_outer_contacts"] == 0
    gapped = ElasticContactTube(sliding_mesh(AB, c, 32, 4, gap=0.5), c)
    assert not np.any(np.asarray(gapped.initial_displacement()))
    assert gapped.initial_gap == pytest.approx(0.5, rel=1e-14)


def test_the_tube_slides_in_its_confinement_at_no_cost(x64):
    """Frictionless: at a converged state (g = 1.05, μ_c/μ = 1, 32×4) the tube rotated by two
    cell angles (a symmetry of the alternating mesh) inside the unmoved confinement has the
    same energy to round-off: the bodies meet only through the contact barrier. (Glued
    bodies would shear their interface.)"""
    import jax.numpy as jnp

    from jaxgrow.confinement import ElasticContactTube

    c = Confinement(1.0, 4.0)
    tube = ElasticContactTube(sliding_mesh(AB, c, 32, 4, confinement_n_theta=32), c)
    path = tube.grow(1.05, dg=0.025)
    assert path.status == "converged", path.message
    y = np.asarray(path.u[-1]).reshape(-1, 2)
    X = np.asarray(tube.params.X)
    x = X + y
    n_tube = 5 * 32
    phi = 2 * 2 * np.pi / 32
    Q = np.array([[np.cos(phi), -np.sin(phi)], [np.sin(phi), np.cos(phi)]])
    xr = x.copy()
    xr[:n_tube] = x[:n_tube] @ Q.T
    contact = tube.build_contact(y.ravel())
    growth = tube.growth(1.05)
    e0 = float(tube.contact_energy(jnp.asarray(y.ravel()), tube.params, growth, contact))
    yr = (xr - X).ravel()
    e1 = float(tube.contact_energy(jnp.asarray(yr), tube.params, growth, tube.build_contact(yr)))
    assert abs(e1 - e0) < 1e-10 * abs(e0)


@pytest.mark.slow
def test_stiff_sliding_confinement_first_solve_converges_on_a_fine_mesh(x64):
    """μ_c/μ = 10⁴, A/B = 0.9 on 256×4: the gel's bulk modulus (10³ times the tube's) lifts
    the residual's round-off floor above the tube's, and the solve at g = 1 must still end
    there. Its state: the tube stress-free inside the gel, so the inner surface's mean
    radius lies within the start's shrink of 2d̂_s below A (d̂_s ≈ 2.2e-4 B here). The
    confinement has the tube's count (the round-off floor does not depend on it; twice the
    count would give it 512 cells around and 29 000 nodes)."""
    import jax.numpy as jnp

    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.solvers.newton import NewtonStatus

    c = Confinement(1e4, 4.0)
    tube = ElasticContactTube(sliding_mesh(0.9, c, 256, 4, confinement_n_theta=256), c)
    state, _, _ = tube.solve_contact(tube.initial_displacement(), g=1.0)
    assert int(state.status) == NewtonStatus.CONVERGED, int(state.status)
    x = np.asarray(tube.params.X) + np.asarray(state.y).reshape(-1, 2)
    a = float(np.mean(np.linalg.norm(x[tube.mesh.inner_nodes], axis=1)))
    assert 0.9 - 2 * tube.contact_dhat <= a <= 0.9 + 1e-9
    assert float(jnp.max(jnp.asarray(tube.confinement_gaps(state.y)))) < tube.contact_dhat


def _sliding(mu, D, layers=None, n=(64, 8), g=1.15, gap=0.0):
    from jaxgrow.confinement import ElasticContactTube

    c = Confinement(mu, D)
    tube = ElasticContactTube(sliding_mesh(AB, c, *n, layers=layers, gap=gap), c, layers=layers)
    path = tube.grow(g, dg=0.05)
    assert path.status == "converged", path.message
    return tube, path


@pytest.mark.slow
@pytest.mark.parametrize("layers", [None, Layers.inner_layer(AB, 0.2, 10.0)],
                         ids=["one material", "T0.2 M10"])
def test_fe_inner_radius_in_a_frictionless_confinement_against_the_closed_form(x64, layers):
    """μ_c/μ = 1, D = 4, g = 1.15 (64×8 tube), the tube free to slide: the FE inner radius
    within 3e-3 of theory.layered_state (measured 5.5e-4 for one material), the path's
    ``inner_radius_theory`` being that closed form; the tube stays on its confinement."""
    tube, path = _sliding(1.0, 4.0, layers)
    exact = theory.layered_state(1.15, AB, layers, tube.initial_gap, 1.0, 4.0).a
    assert path.inner_radius_theory[-1] == pytest.approx(exact, rel=1e-12)
    assert abs(path.inner_radius[-1] / exact - 1) < 3e-3
    assert max(path.extra["max_wall_gap"][1:]) < 2 * tube.contact_dhat


@pytest.mark.slow
def test_stiff_frictionless_confinement_recovers_the_rigid_wall(x64):
    """μ_c/μ = 10⁴: the sliding FE inner radius within 0.5 % of the rigid-wall FE on the same
    tube mesh (measured 5.6e-4 relative at g = 1.15)."""
    from jaxgrow.mesh import annulus_mesh
    from jaxgrow.model import ConfinedTube

    _, path = _sliding(1e4, 4.0)
    rigid = ConfinedTube(annulus_mesh(AB, 64, 8)).grow(1.15, dg=0.05)
    assert abs(path.inner_radius[-1] / rigid.inner_radius[-1] - 1) < 5e-3


def test_cli_grow_elastic_summary(tmp_path):
    """`jaxgrow grow --confinement elastic` with a gap: the summary's closed form is that of
    the compliant confinement with the gap, the FE inner radius within 3e-3 of it, the
    confinement described as elastic (⌈ln 3/(2π/64)⌉ = 12 cells across, twice the tube's
    cells around), self-contact on (the bodies' contact)."""
    import json

    out = tmp_path / "run"
    res = _cli("grow", "--ab", "0.6", "--gap", "0.25", "--g-max", "1.2", "--steps", "4",
               "--n-theta", "64", "--n-r", "4", "--confinement", "elastic",
               "--mu-confinement", "2", "--confinement-outer", "3", "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    assert s["parameters"]["confinement"] == {"kind": "elastic", "mu_relative": 2.0,
                                              "outer": 3.0, "cells": 12, "cells_around": 128}
    exact = theory.layered_state(1.2, AB, None, 0.25, 2.0, 3.0).a
    assert s["inner_radius_theory"][-1] == pytest.approx(exact, rel=1e-12)
    assert abs(s["inner_radius"][-1] / exact - 1) < 3e-3
    assert s["events"]["detach"] is None and "confinement's deformed" in s["definitions"]["events"]


@pytest.mark.parametrize("n_conf", [32, 34])
def test_a_state_of_the_tube_alone_carried_into_its_confinement(x64, n_conf):
    """state_of_tube: a rigid-wall state (the tube's own mesh, whose nodes are the sliding
    mesh's first ones) with the confinement at rest. A tube already 2d̂_s inside the
    confinement's polygon is carried as it is: shrunk by s about the centre it lies
    (s + SEPARATION)·cos(π/n_θ) from every edge (a node that far inside a vertex). A tube
    on the circle R = 1 but turned by half a cell, its outer nodes between the polygon's
    vertices and so outside it (the checker reports the two surfaces crossing), is scaled
    back inside: every node then lies at least 2d̂_s inside every edge's line, the nearest
    exactly 2d̂_s. A state of the wrong size is refused."""
    from jaxgrow.check import check_mesh_state
    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.mesh import annulus_mesh
    from jaxgrow.tube.contact import ring_nodes

    c = Confinement(1e4, 4.0)
    tube = ElasticContactTube(sliding_mesh(0.9, c, 32, 4, confinement_n_theta=n_conf), c)
    own = annulus_mesh(0.9, 32, 4)
    np.testing.assert_array_equal(tube.mesh.nodes[:own.n_nodes], own.nodes)
    if n_conf == 32:
        s = 5e-3
        assert (s + SEPARATION) * np.cos(np.pi / 32) > 2 * tube.contact_dhat
        y = tube.state_of_tube((-s * own.nodes).ravel())
        assert not np.any(y[own.n_dofs:])
        np.testing.assert_allclose(tube.confinement_gaps(y),
                                   (s + SEPARATION) * np.cos(np.pi / 32), rtol=1e-9)
    q = np.pi / 32
    turned = own.nodes @ np.array([[np.cos(q), np.sin(q)], [-np.sin(q), np.cos(q)]])
    X = np.asarray(tube.params.X)
    a = X[ring_nodes(tube.mesh, tube.confinement_ring)]
    e = np.roll(a, -1, axis=0) - a
    normal = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1)[:, None]
    inside = lambda x: np.min(np.sum(a * normal, 1)[None] - x @ normal.T)  # noqa: E731
    assert inside(turned) < -1e-4  # the turned tube pokes out between the vertices
    poking = np.zeros_like(X)
    poking[:own.n_nodes] = turned - own.nodes
    assert check_mesh_state(tube.mesh, poking, None).n_crossings > 0  # the checker sees it
    y = tube.state_of_tube((turned - own.nodes).ravel())
    assert check_mesh_state(tube.mesh, y, None).valid
    x = X + y.reshape(-1, 2)
    assert inside(x[:own.n_nodes]) == pytest.approx(2 * tube.contact_dhat, rel=1e-9)
    assert np.min(tube.confinement_gaps(y)) >= 2 * tube.contact_dhat * (1 - 1e-9)
    with pytest.raises(ValueError, match="320 entries"):
        tube.state_of_tube(np.zeros(tube.mesh.n_dofs))


def test_an_onset_of_a_given_model_refuses_the_options_of_its_own(x64):
    """energy_onset(tube=...) takes the model and its mesh as given: a gap, a base mesh or
    ContactTube options beside it are refused before anything is solved."""
    from jaxgrow.confinement import ElasticContactTube
    from jaxgrow.onset import energy_onset

    c = Confinement(1e4, 4.0)
    tube = ElasticContactTube(sliding_mesh(0.9, c, 32, 4), c)
    for kw in ({"gap": 0.5}, {"kappa": 1e3}, {"base_mesh": tube.mesh}):
        with pytest.raises(ValueError, match="with tube= the model and its mesh are given"):
            energy_onset(0.9, "detach", 2.0, tube=tube, **kw)
