"""The geometric checker: hand-built states with known answers, an exact brute-force
cross-check of the segment test, timing at ~600 segments, VTU field data, and the CLI."""

import ast
import dataclasses
import json
import os
from fractions import Fraction
from pathlib import Path

import meshio
import numpy as np
import pytest

from jaxgrow import annulus_mesh
from jaxgrow.check import (boundary_edges_from_triangles, check_mesh_state, check_state,
                           segment_pairs_intersect)
from jaxgrow.cli import main
from jaxgrow.io import read_vtu, read_vtu_field_data, write_vtu

NO_TRI = np.zeros((0, 3), dtype=np.int64)


# ---------------------------------------------------------------------- exact reference
def exact_intersect(p1, p2, p3, p4) -> bool:
    """Closed segments p1p2 and p3p4 intersect? Exact rational arithmetic on the float
    inputs, by solving p1 + t (p2 − p1) = p3 + s (p4 − p3) for (t, s) (Cramer's rule), and
    for parallel segments by projecting onto the common line."""
    p1, p2, p3, p4 = ([Fraction(float(v)) for v in p] for p in (p1, p2, p3, p4))
    r = (p2[0] - p1[0], p2[1] - p1[1])
    d = (p4[0] - p3[0], p4[1] - p3[1])
    w = (p3[0] - p1[0], p3[1] - p1[1])
    den = r[0] * d[1] - r[1] * d[0]
    if den != 0:
        t = (w[0] * d[1] - w[1] * d[0]) / den
        s = (w[0] * r[1] - w[1] * r[0]) / den
        return 0 <= t <= 1 and 0 <= s <= 1
    if r == (0, 0) or d == (0, 0):
        raise ValueError("zero-length segment in the reference")
    if w[0] * r[1] - w[1] * r[0] != 0:
        return False  # parallel, on different lines
    rr = r[0] * r[0] + r[1] * r[1]
    t0 = (w[0] * r[0] + w[1] * r[1]) / rr
    t1 = ((p4[0] - p1[0]) * r[0] + (p4[1] - p1[1]) * r[1]) / rr
    return max(min(t0, t1), 0) <= min(max(t0, t1), 1)


def brute_force_pairs(x, edges):
    out = []
    for i in range(len(edges)):
        for j in range(i + 1, len(edges)):
            if set(edges[i]) & set(edges[j]):
                continue
            if exact_intersect(x[edges[i][0]], x[edges[i][1]], x[edges[j][0]], x[edges[j][1]]):
                out.append((i, j))
    return out


def segments(*segs):
    """Nodes and edges for separate segments (no shared nodes)."""
    x = np.array([p for s in segs for p in s], dtype=float)
    return x, np.arange(len(x)).reshape(-1, 2)


def crossings(x, edges):
    r = check_state(x, np.zeros_like(x), NO_TRI, edges, None)
    return [tuple(p) for p in r.crossing_pairs]


# ---------------------------------------------------------------------- inversion
SQUARE = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
SQUARE_TRI = np.array([[0, 1, 2], [0, 2, 3]])


def test_flipped_triangle_counted_once():
    u = np.zeros((4, 2))
    u[3] = [0.8, -0.8]  # node 3 to (0.8, 0.2): right of the diagonal 0→2
    r = check_state(SQUARE, u, SQUARE_TRI, boundary_edges_from_triangles(SQUARE_TRI), None)
    assert r.n_inverted == 1 and r.inverted_triangles.tolist() == [1]
    # triangle (0,0), (1,1), (0.8,0.2): signed area ½(1·0.2 − 1·0.8) = −0.3; reference 0.5
    assert r.min_area_ratio == pytest.approx(-0.6, rel=1e-14)
    assert r.n_crossings == 0 and not r.valid
    assert "1 inverted triangle" in r.message and r.message.startswith("invalid")


def test_reflection_inverts_every_triangle_and_degenerate_counts():
    m = annulus_mesh(0.6, 16, 2)
    u = np.stack([-2 * m.nodes[:, 0], np.zeros(m.n_nodes)], 1)  # x → −x
    r = check_mesh_state(m, u, None)
    assert r.n_inverted == m.n_elements
    assert r.min_area_ratio == pytest.approx(-1.0, rel=1e-12)
    u = np.zeros((4, 2))
    u[3] = [0.5, -0.5]  # node 3 onto the diagonal: zero area is not a valid triangle
    r = check_state(SQUARE, u, SQUARE_TRI, [[0, 1], [1, 2]], None)
    assert r.n_inverted == 1 and r.min_area_ratio == 0.0


def test_uniform_expansion_and_rotation():
    m = annulus_mesh(0.6, 32, 4)
    r = check_mesh_state(m, 0.05 * m.nodes, 1.1)
    assert r.valid and r.min_area_ratio == pytest.approx(1.05**2, rel=1e-12)
    assert r.max_radius_minus_wall == pytest.approx(1.05 - 1.1, abs=1e-12)
    r = check_mesh_state(m, 0.05 * m.nodes, 1.04)  # every outer node at 1.05 > 1.04
    assert not r.valid and r.n_outside == m.n_theta
    assert sorted(r.outside_nodes.tolist()) == sorted(m.outer_nodes.tolist())
    assert r.max_radius_minus_wall == pytest.approx(0.01, abs=1e-12)
    c, s = np.cos(0.7), np.sin(0.7)
    rot = m.nodes @ np.array([[c, s], [-s, c]]) - m.nodes
    r = check_mesh_state(m, rot.ravel(), 1 + 1e-9)  # flat (2N,) displacement accepted
    assert r.valid and r.min_area_ratio == pytest.approx(1.0, rel=1e-12)


# ---------------------------------------------------------------------- segments
def test_two_crossing_segments():
    x, e = segments([(0, 0), (1, 1)], [(0, 1), (1, 0)])
    r = check_state(x, np.zeros_like(x), NO_TRI, e, None)
    assert r.n_crossings == 1 and r.crossing_pairs.tolist() == [[0, 1]] and not r.valid
    assert "crossing" in r.message


@pytest.mark.parametrize(
    "s1, s2, hit",
    [
        ([(0, 0), (2, 0)], [(1, 0), (1, 1)], True),     # T: endpoint inside the other
        ([(0, 0), (2, 0)], [(1, 1), (1, 0)], True),     # same, other endpoint order
        ([(0, 0), (2, 0)], [(1, 0), (3, 0)], True),     # collinear overlap
        ([(0, 0), (3, 0)], [(1, 0), (2, 0)], True),     # collinear containment
        ([(0, 0), (2, 0)], [(2, 0), (0, 0)], True),     # coincident, other node ids
        ([(0, 0), (1, 0)], [(1, 0), (2, 0)], True),     # collinear, end to end, other node ids
        ([(0, 0), (1, 0)], [(1, 0), (1, 1)], True),     # coincident endpoints (corner)
        ([(0, 0), (1, 1)], [(0.5, 0.5), (2, 0)], True),  # endpoint on a diagonal
        ([(0.125, 0.25), (0.625, 0.75)], [(0.375, 0.5), (0.0, 1.0)], True),  # dyadic, exact touch
        ([(0, 0), (1, 0)], [(2, 0), (3, 0)], False),    # collinear, disjoint
        ([(0, 0), (1, 0)], [(0, 1e-12), (1, 1e-12)], False),  # parallel, close
        ([(0, 0), (2, 0)], [(1, 1e-12), (1, 1)], False),  # near-T, just off
        ([(0, 0), (1, 1)], [(2, 2.5), (3, 0)], False),  # would cross the extended line only
    ],
)
def test_touching_and_collinear_cases(s1, s2, hit):
    assert exact_intersect(*s1, *s2) == hit  # the hand-made answer agrees with the reference
    x, e = segments(s1, s2)
    assert crossings(x, e) == ([(0, 1)] if hit else [])
    x, e = segments(s2, s1)
    assert crossings(x, e) == ([(0, 1)] if hit else [])


def test_segments_sharing_a_node_are_not_reported():
    x = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.5], [2.0, 0.0], [0.5, 0.0]])
    assert crossings(x, np.array([[0, 1], [1, 2]])) == []  # a corner
    assert crossings(x, np.array([[0, 3], [3, 4]])) == []  # folded back onto itself
    assert crossings(x, np.array([[0, 1], [0, 1]])) == []  # the same edge twice
    assert crossings(x, np.array([[0, 3], [4, 2]])) == [(0, 1)]  # node 4 on 0–3, no shared id


@pytest.mark.parametrize("seed", range(4))
def test_random_segments_match_exact_brute_force(seed):
    rng = np.random.default_rng(seed)
    # (a) generic float segments: polyline (consecutive edges share a node) + free segments
    n_poly, n_free = 40, 40
    pts = rng.uniform(-1, 1, size=(n_poly + 1 + 2 * n_free, 2))
    poly = np.stack([np.arange(n_poly), np.arange(1, n_poly + 1)], 1)
    free = n_poly + 1 + np.arange(2 * n_free).reshape(-1, 2)
    edges = np.concatenate([poly, free])[rng.permutation(n_poly + n_free)]
    assert crossings(pts, edges) == brute_force_pairs(pts, edges.tolist())
    # (b) small-integer coordinates: many touching, collinear and overlapping pairs
    pts = rng.integers(0, 5, size=(120, 2)).astype(float)
    edges = rng.choice(120, size=(70, 2))
    edges = edges[edges[:, 0] != edges[:, 1]]
    edges = edges[np.any(pts[edges[:, 0]] != pts[edges[:, 1]], axis=1)]  # no zero-length
    ref = brute_force_pairs(pts, edges.tolist())
    assert len(ref) > 50  # the case is degenerate-rich
    assert crossings(pts, edges) == ref
    # the pair predicate alone, without the broad phase, on the same pairs
    i, j = np.triu_indices(len(edges), 1)
    hit = segment_pairs_intersect(pts[edges[i, 0]], pts[edges[i, 1]], pts[edges[j, 0]], pts[edges[j, 1]])
    shared = np.array([bool(set(edges[a]) & set(edges[b])) for a, b in zip(i, j)])
    assert sorted(zip(i[hit & ~shared].tolist(), j[hit & ~shared].tolist())) == ref


# ---------------------------------------------------------------------- wall
def test_node_exactly_at_the_wall_is_a_violation():
    x = np.array([[1.0, 0.0], [0.0, -0.5], [3.0, 4.0]])
    tri = NO_TRI
    r = check_state(x[:2], np.zeros((2, 2)), tri, np.zeros((0, 2), int), 1.0)
    assert r.n_outside == 1 and r.outside_nodes.tolist() == [0] and not r.valid
    assert r.max_radius_minus_wall == 0.0 and "wall" in r.message
    r = check_state(x, np.zeros((3, 2)), tri, np.zeros((0, 2), int), 5.0)  # |(3, 4)| = 5 exactly
    assert r.outside_nodes.tolist() == [2] and r.max_radius_minus_wall == 0.0
    r = check_state(x[:2], np.zeros((2, 2)), tri, np.zeros((0, 2), int), 1.0 + 1e-12)
    assert r.valid and r.n_outside == 0
    r = check_state(x, np.zeros((3, 2)), tri, np.zeros((0, 2), int), None)  # wall skipped
    assert r.valid and r.n_outside == 0 and np.isnan(r.max_radius_minus_wall)
    assert r.wall_radius is None and "wall not checked" in r.message


@pytest.mark.parametrize("pattern", ["crossed", "alternating", "one-way"])
def test_reference_annulus_is_valid(pattern):
    m = annulus_mesh(0.6, 32, 4, pattern=pattern)
    r = check_mesh_state(m, np.zeros_like(m.nodes), 1 + 1e-9)
    assert r.valid, r.message
    assert r.n_inverted == 0 and r.n_crossings == 0 and r.n_outside == 0
    assert r.min_area_ratio == 1.0 and r.message.startswith("valid")
    assert abs(r.max_radius_minus_wall + 1e-9) < 1e-15
    # the outer node at θ = 0 is (1, 0) exactly: on a wall of radius 1 it is a violation
    r = check_mesh_state(m, np.zeros_like(m.nodes), 1.0)
    assert not r.valid and m.outer_nodes[0] in r.outside_nodes


def test_boundary_edges_from_triangles_are_the_mesh_loops():
    for pattern in ("crossed", "alternating"):
        m = annulus_mesh(0.7, 24, 3, pattern=pattern)
        b = boundary_edges_from_triangles(m.triangles)
        loops = np.concatenate([m.inner_edges, m.outer_edges])
        assert len(b) == len(loops) == 2 * m.n_theta
        assert set(map(tuple, b.tolist())) == set(map(tuple, loops.tolist()))  # same orientation
    assert boundary_edges_from_triangles(SQUARE_TRI).tolist() == [[0, 1], [1, 2], [2, 3], [3, 0]]


def test_node_across_the_opposite_inner_edge():
    m = annulus_mesh(0.6, 32, 4)
    u = np.zeros_like(m.nodes)
    u[m.inner_nodes[0]] = [-1.3, 0.0]  # (0.6, 0) → (−0.7, 0): into the wall across the bore
    r = check_mesh_state(m, u, 1 + 1e-9)
    edges = np.concatenate([m.inner_edges, m.outer_edges])
    ref = brute_force_pairs(m.nodes + u, edges.tolist())
    assert len(ref) >= 2 and [tuple(p) for p in r.crossing_pairs] == ref
    assert all(m.inner_nodes[0] in edges[i] or m.inner_nodes[0] in edges[j] for i, j in ref)
    assert not r.valid and "crossing" in r.message
    # inversions against an independent determinant (how many depends on the triangulation)
    x = m.nodes + u
    dets = np.linalg.det(np.stack([x[m.triangles[:, 1]] - x[m.triangles[:, 0]],
                                   x[m.triangles[:, 2]] - x[m.triangles[:, 0]]], axis=1))
    assert r.n_inverted == int(np.sum(dets <= 0))


@pytest.mark.parametrize(
    "kwargs, word",
    [
        (dict(displacement=np.full((4, 2), np.nan)), "displacement"),
        (dict(nodes_ref=np.array([[0, 0], [1, 0], [1, np.inf], [0, 1.0]])), "nodes_ref"),
        (dict(displacement=np.zeros((3, 2))), "displacement"),
        (dict(triangles=np.array([[0, 1, 4]])), "triangles"),
        (dict(triangles=np.array([[0, 1, 1]])), "degenerate"),
        (dict(boundary_edges=np.array([[0, 0]])), "boundary_edges"),
        (dict(wall_radius=-1.0), "wall_radius"),
        (dict(wall_radius=float("nan")), "wall_radius"),
    ],
)
def test_bad_arguments_raise(kwargs, word):
    args = dict(nodes_ref=SQUARE, displacement=np.zeros((4, 2)), triangles=SQUARE_TRI,
                boundary_edges=[[0, 1]], wall_radius=2.0)
    args.update(kwargs)
    with pytest.raises(ValueError, match=word):
        check_state(**args)


def test_check_module_imports_no_jax_model_or_contact():
    src = Path(__file__).resolve().parents[1] / "jaxgrow" / "check.py"
    names = set()
    for node in ast.walk(ast.parse(src.read_text())):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
    assert not any(n.split(".")[0] in ("jax", "jaxlib") for n in names), names
    assert not names & {".model", ".contact", "jaxgrow.model", "jaxgrow.contact", "."}, names


def test_600_boundary_segments_valid_state():
    """A uniformly expanded, slightly perturbed annulus of 600 boundary segments is valid;
    moving one outer node beyond the wall makes exactly one violation. (Timing lives in no
    test: the check takes ~4 ms here.)"""
    m = annulus_mesh(0.6, 300, 4)  # 600 boundary segments
    rng = np.random.default_rng(1)
    u = 0.02 * m.nodes + 1e-4 * rng.standard_normal(m.nodes.shape)
    r = check_mesh_state(m, u, 1.1)
    assert r.n_boundary_edges == 600 and r.valid
    k = m.outer_nodes[7]
    u[k] = 1.2 * m.nodes[k]
    r = check_mesh_state(m, u, 1.1)
    assert r.n_outside == 1 and not r.valid


# ---------------------------------------------------------------------- VTU and CLI
def write_state(path, mesh, u, field_data=None):
    write_vtu(path, mesh, u, {"layer": mesh.element_layer}, field_data=field_data)


def test_vtu_field_data_round_trip(tmp_path):
    m = annulus_mesh(0.6, 16, 2)
    f = tmp_path / "s.vtu"
    write_state(f, m, np.zeros_like(m.nodes), {"wall_radius": 1 + 1e-9, "g": 1.1, "v": [0.1, 1 / 3]})
    fd = read_vtu_field_data(f)
    assert fd["wall_radius"] == 1 + 1e-9 and fd["g"] == 1.1  # exact
    np.testing.assert_array_equal(fd["v"], [0.1, 1 / 3])
    assert meshio.read(f).field_data.keys() == {"wall_radius", "g", "v"}
    nodes, disp, tri, cd = read_vtu(f)  # the old reader is unchanged
    np.testing.assert_array_equal(nodes, m.nodes)
    np.testing.assert_array_equal(tri, m.triangles)
    assert set(cd) == {"layer"}
    write_state(tmp_path / "plain.vtu", m, np.zeros_like(m.nodes))
    assert read_vtu_field_data(tmp_path / "plain.vtu") == {}


def run_cli(capfd, *argv):
    code = main(["check", *map(str, argv)])
    out, err = capfd.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def mesh():
    return annulus_mesh(0.6, 32, 4)


def test_cli_valid_state(tmp_path, capfd, mesh):
    f = tmp_path / "ok.vtu"
    write_state(f, mesh, np.zeros_like(mesh.nodes), {"wall_radius": 1 + 1e-9})
    code, out, err = run_cli(capfd, f)
    assert code == 0 and err == ""
    assert len(out.strip().splitlines()) == 1 and out.startswith("valid")
    code, out, err = run_cli(capfd, f, "--json")
    d = json.loads(out)
    assert code == 0 and len(out.strip().splitlines()) == 1
    assert d["valid"] is True and d["wall_radius"] == 1 + 1e-9 and d["wall_radius_source"] == "field data"
    assert d["n_boundary_edges"] == 2 * mesh.n_theta and d["n_triangles"] == mesh.n_elements
    # --wall-radius overrides the field data: radius 1 puts the node (1, 0) on the wall
    code, out, _ = run_cli(capfd, f, "--wall-radius", "1.0")
    assert code == 1 and out.startswith("invalid") and "wall" in out


def test_cli_without_wall_radius_refuses_unless_no_wall(tmp_path, capfd, mesh):
    """No --wall-radius and no field data: the checker cannot check the wall, so it refuses
    (exit 2, one line); with --no-wall it checks the rest and says, once, that the wall was
    not checked."""
    f = tmp_path / "nowall.vtu"
    write_state(f, mesh, 0.5 * mesh.nodes)  # outside any wall of radius < 1.5
    code, out, err = run_cli(capfd, f, "--json")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "wall_radius" in err and "--no-wall" in err
    code, out, err = run_cli(capfd, f, "--json", "--no-wall")
    d = json.loads(out)
    assert code == 0 and d["valid"] and d["wall_radius"] is None and d["max_radius_minus_wall"] is None
    assert len(err.strip().splitlines()) == 1 and "notice" in err and "wall" in err


def test_cli_refuses_a_vtu_without_displacement(tmp_path, capfd, mesh):
    """A VTU with no point field 'displacement' is refused (exit 2), never read as zero
    displacement and called valid."""
    import meshio

    f = tmp_path / "nodisp.vtu"
    pts = np.column_stack([mesh.nodes, np.zeros(mesh.n_nodes)])
    meshio.write(f, meshio.Mesh(pts, [("triangle", np.asarray(mesh.triangles))]))
    code, out, err = run_cli(capfd, f, "--wall-radius", "1.0")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "displacement" in err


def test_cli_invalid_states(tmp_path, capfd, mesh):
    u = np.zeros_like(mesh.nodes)
    u[mesh.inner_nodes[0]] = [-1.3, 0.0]
    f = tmp_path / "crossed.vtu"
    write_state(f, mesh, u, {"wall_radius": 1 + 1e-9})
    code, out, _ = run_cli(capfd, f)
    assert code == 1 and len(out.strip().splitlines()) == 1
    assert out.startswith("invalid") and "crossing" in out
    code, out, _ = run_cli(capfd, f, "--json")
    d = json.loads(out)
    edges = boundary_edges_from_triangles(mesh.triangles)
    assert code == 1 and d["valid"] is False and d["n_crossings"] >= 2
    assert [tuple(p) for p in d["crossing_pairs"]] == brute_force_pairs(mesh.nodes + u, edges.tolist())

    u = np.zeros_like(mesh.nodes)
    u[mesh.inner_nodes[0]] = 0.5 * mesh.nodes[mesh.inner_nodes[0]]  # radius 0.6 → 0.9
    f = tmp_path / "inverted.vtu"
    write_state(f, mesh, u, {"wall_radius": 1 + 1e-9})
    code, out, _ = run_cli(capfd, f, "--json")
    d = json.loads(out)
    x = mesh.nodes + u
    t = mesh.triangles
    dets = np.linalg.det(np.stack([x[t[:, 1]] - x[t[:, 0]], x[t[:, 2]] - x[t[:, 0]]], axis=1))
    assert code == 1 and d["n_inverted"] == int(np.sum(dets <= 0)) >= 1
    assert d["inverted_triangles"] == np.flatnonzero(dets <= 0).tolist()
    assert d["min_area_ratio"] == pytest.approx((dets / (2 * mesh.element_areas())).min(), rel=1e-12)
    assert "inverted" in d["message"]

    u = np.zeros_like(mesh.nodes)
    u[mesh.outer_nodes[5]] = 0.01 * mesh.nodes[mesh.outer_nodes[5]]
    f = tmp_path / "outside.vtu"
    write_state(f, mesh, u, {"wall_radius": 1 + 1e-9})
    code, out, _ = run_cli(capfd, f, "--json")
    d = json.loads(out)
    assert code == 1 and d["n_outside"] == 1 and d["outside_nodes"] == [int(mesh.outer_nodes[5])]
    assert d["n_inverted"] == 0 and d["n_crossings"] == 0
    assert d["max_radius_minus_wall"] == pytest.approx(0.01 - 1e-9, abs=1e-12)


def _bad_files(tmp_path, mesh):
    garbage = tmp_path / "garbage.vtu"
    garbage.write_text("not xml at all\n")
    lines = tmp_path / "lines.vtu"
    meshio.write(lines, meshio.Mesh(np.zeros((3, 3)), [("line", np.array([[0, 1], [1, 2]]))]))
    nan_u = np.zeros_like(mesh.nodes)
    nan_u[3, 1] = np.nan
    write_state(tmp_path / "nan_u.vtu", mesh, nan_u)
    nan_x = mesh.nodes.copy()
    nan_x[7, 0] = np.nan
    write_state(tmp_path / "nan_x.vtu", dataclasses.replace(mesh, nodes=nan_x), np.zeros_like(nan_x))
    write_state(tmp_path / "bad_wall.vtu", mesh, np.zeros_like(mesh.nodes), {"wall_radius": -1.0})
    (tmp_path / "folder.vtu").mkdir()


@pytest.mark.parametrize(
    "argv, word",
    [
        (["missing.vtu"], "does not exist"),
        (["garbage.vtu"], "not a readable VTU"),
        (["folder.vtu"], "folder"),
        (["lines.vtu"], "not a triangle mesh"),
        (["nan_u.vtu"], "non-finite"),
        (["nan_x.vtu"], "non-finite"),
        (["bad_wall.vtu"], "wall_radius"),
        (["nan_u.vtu", "--wall-radius", "-1"], "--wall-radius"),
        (["nan_u.vtu", "--wall-radius", "nan"], "--wall-radius"),
        (["nan_u.vtu", "--wall-radius", "one"], "--wall-radius"),
        ([], "FILE.vtu"),
    ],
)
def test_cli_bad_input(tmp_path, capfd, mesh, argv, word):
    _bad_files(tmp_path, mesh)
    before = sorted(os.listdir(tmp_path))
    argv = [str(tmp_path / a) if a.endswith(".vtu") else a for a in argv]
    try:
        code = main(["check", *argv])
    except SystemExit as exc:  # argparse errors
        code = exc.code
    out, err = capfd.readouterr()
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert word in lines[0] and "error" in lines[0]
    assert sorted(os.listdir(tmp_path)) == before  # nothing written


def test_grow_then_check_final_state(tmp_path, capfd):
    """The VTU written by `jaxgrow grow` carries the wall radius and g; `check` reads them."""
    out = tmp_path / "run"
    code = main(["grow", "--ab", "0.6", "--g-max", "1.03", "--steps", "3", "--n-theta", "32",
                 "--n-r", "4", "--out", str(out), "--quiet"])
    assert code == 0
    fd = read_vtu_field_data(out / "final.vtu")
    summary = json.loads((out / "summary.json").read_text())
    assert fd["wall_radius"] == summary["parameters"]["wall_radius"] == 1.0
    assert fd["g"] == summary["g"][-1] == pytest.approx(1.03, abs=1e-12)
    capfd.readouterr()
    code, stdout, err = run_cli(capfd, out / "final.vtu", "--json")
    d = json.loads(stdout)
    assert code == 0 and d["valid"] and d["wall_radius_source"] == "field data" and err == ""
    assert d["min_area_ratio"] == pytest.approx(summary["min_J"][-1], rel=1e-8)


def test_checker_flags_the_interlock_found_after_a_thin_tube_snap():
    """A real state (A/B = 0.9, 96×12, 0.01 h, g = 2.025, just after the inward snap) in
    which inner nodes 21 and 59 interlock at ~2e-5 (below the contact d̂ of 5.9e-4): each lies
    on the far side of the other's edges while every point–edge distance stays positive. The
    checker must call it invalid; the crossing is confirmed by plain orientation signs."""
    import pathlib

    from jaxgrow.mesh import annulus_mesh

    data = np.load(pathlib.Path(__file__).parent / "data" / "interlock_ab0.9_96x12.npz")
    mesh = annulus_mesh(0.9, 96, 12).with_imperfection(0.01, seed=0)
    res = check_mesh_state(mesh, data["u"], None)
    assert not res.valid
    assert sorted(map(tuple, res.crossing_pairs.tolist())) == [(37, 74), (37, 75)]
    x = mesh.nodes + data["u"].reshape(-1, 2)
    edges = np.concatenate([mesh.inner_edges, mesh.outer_edges])

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    for j in (74, 75):
        (a, b), (c, d) = x[edges[37]], x[edges[j]]
        assert orient(a, b, c) * orient(a, b, d) < 0 and orient(c, d, a) * orient(c, d, b) < 0
    # the state before it (g = 2.024375) is valid
    assert check_mesh_state(mesh, data["u_prev"], None).valid
