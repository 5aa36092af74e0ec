"""Structured annulus meshes (jaxgrow.mesh): counts, exact polygon areas, topology, boundaries."""

from collections import Counter

import numpy as np
import pytest

from jaxgrow.mesh import PATTERNS, annulus_mesh, radial_positions

N_THETA, N_R = 24, 4


def polygon_ring_area(n, r_in, r_out):
    """Exact area between two concentric regular n-gons with circumradii r_in < r_out."""
    return 0.5 * n * np.sin(2 * np.pi / n) * (r_out**2 - r_in**2)


def shoelace(points):
    x, y = points[:, 0], points[:, 1]
    return 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)


@pytest.mark.parametrize(
    "pattern, n_nodes, n_elems",
    [
        ("crossed", N_THETA * (N_R + 1) + N_THETA * N_R, 4 * N_THETA * N_R),
        ("alternating", N_THETA * (N_R + 1), 2 * N_THETA * N_R),
        ("one-way", N_THETA * (N_R + 1), 2 * N_THETA * N_R),
    ],
)
def test_counts(pattern, n_nodes, n_elems):
    m = annulus_mesh(0.6, N_THETA, N_R, pattern=pattern)
    assert m.n_nodes == n_nodes
    assert m.n_dofs == 2 * n_nodes
    assert m.n_elements == n_elems
    assert m.triangles.shape == (n_elems, 3)
    assert m.element_layer.shape == (n_elems,)
    assert m.inner_edges.shape == m.outer_edges.shape == (N_THETA, 2)
    # every node is used by some triangle
    assert np.array_equal(np.unique(m.triangles), np.arange(n_nodes))
    # Euler characteristic of an annulus: V − E + F = 0
    edges = {tuple(sorted(e)) for t in m.triangles for e in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
    assert n_nodes - len(edges) + n_elems == 0


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("ab, grading", [(0.6, 1.0), (0.75, 1.5), (0.3, 3.0)])
def test_areas_positive_and_sum_to_polygon_area(pattern, ab, grading):
    m = annulus_mesh(ab, N_THETA, N_R, pattern=pattern, grading=grading)
    areas = m.element_areas()
    assert np.all(areas > 0)
    exact = polygon_ring_area(N_THETA, ab, 1.0)
    assert abs(areas.sum() - exact) < 1e-13
    # the polygonal defect relative to the true annulus is positive and has the closed form
    assert np.pi * (1 - ab**2) - areas.sum() > 0
    # per radial layer: exact area between consecutive ring polygons
    R = m.layer_radii()
    per_layer = np.bincount(m.element_layer, weights=areas, minlength=N_R)
    np.testing.assert_allclose(per_layer, polygon_ring_area(N_THETA, R[:-1], R[1:]), rtol=1e-12)
    # independent area computation from node coordinates (shoelace of each triangle)
    tri_pts = m.nodes[m.triangles]
    direct = np.array([shoelace(p) for p in tri_pts])
    np.testing.assert_allclose(areas, direct, rtol=1e-12, atol=1e-16)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_connectivity_independent_of_geometry(pattern):
    m1 = annulus_mesh(0.5, N_THETA, N_R, pattern=pattern, grading=1.0)
    m2 = annulus_mesh(0.85, N_THETA, N_R, pattern=pattern, grading=2.5)
    for name in ("triangles", "inner_edges", "outer_edges", "inner_nodes", "outer_nodes", "element_layer"):
        assert np.array_equal(getattr(m1, name), getattr(m2, name)), name
    assert not np.allclose(m1.nodes, m2.nodes)
    # an imperfection moves nodes but keeps the connectivity too
    m3 = m1.with_imperfection(0.1, mode=4)
    assert np.array_equal(m3.triangles, m1.triangles)


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("ab", [0.6, 0.9])
def test_boundary_loops(pattern, ab):
    m = annulus_mesh(ab, N_THETA, N_R, pattern=pattern)
    for edges, nodes in ((m.inner_edges, m.inner_nodes), (m.outer_edges, m.outer_nodes)):
        # closed and consecutive
        assert np.array_equal(edges[:, 1], np.roll(edges[:, 0], -1))
        assert set(edges.ravel()) == set(nodes)
        assert len(set(nodes)) == N_THETA
    np.testing.assert_allclose(np.linalg.norm(m.nodes[m.outer_nodes], axis=1), 1.0, rtol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(m.nodes[m.inner_nodes], axis=1), ab, rtol=1e-15)
    # outer loop counter-clockwise, inner clockwise (shoelace sign) with the exact polygon areas
    outer_loop = m.nodes[m.outer_edges[:, 0]]
    inner_loop = m.nodes[m.inner_edges[:, 0]]
    assert shoelace(outer_loop) == pytest.approx(polygon_ring_area(N_THETA, 0, 1), rel=1e-13)
    assert shoelace(inner_loop) == pytest.approx(-polygon_ring_area(N_THETA, 0, ab), rel=1e-13)
    # the boundary is exactly the set of half-edges of CCW triangles without a twin, with the
    # material on their left: it must equal inner_edges ∪ outer_edges as directed edges
    half = Counter()
    for t in m.triangles:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            half[(int(a), int(b))] += 1
    assert max(half.values()) == 1  # consistent orientation, no duplicate triangles
    boundary = {e for e in half if (e[1], e[0]) not in half}
    expected = {tuple(map(int, e)) for e in np.concatenate([m.inner_edges, m.outer_edges])}
    assert boundary == expected


@pytest.mark.parametrize("pattern", PATTERNS)
def test_element_layers_match_radii(pattern):
    m = annulus_mesh(0.6, N_THETA, N_R, pattern=pattern, grading=2.0)
    R = m.layer_radii()
    rad = np.linalg.norm(m.nodes[m.triangles], axis=2)  # (E, 3)
    lay = m.element_layer
    assert np.all(rad.min(axis=1) >= R[lay] - 1e-14)
    assert np.all(rad.max(axis=1) <= R[lay + 1] + 1e-14)
    assert np.array_equal(np.bincount(lay), np.full(N_R, m.n_elements // N_R))


@pytest.mark.parametrize("grading", [1.0, 1.5, 2.0, 4.0])
@pytest.mark.parametrize("ab, n_r", [(0.6, 4), (0.75, 8)])
def test_grading(grading, ab, n_r):
    m = annulus_mesh(ab, N_THETA, n_r, pattern="alternating", grading=grading)
    h = 1 - ab
    ring1 = m.nodes[N_THETA : 2 * N_THETA]
    np.testing.assert_allclose(np.linalg.norm(ring1, axis=1), ab + h * (1 / n_r) ** grading, rtol=1e-14)
    R = radial_positions(ab, n_r, grading)
    assert R[0] == pytest.approx(ab, abs=1e-15) and R[-1] == pytest.approx(1.0, abs=1e-15)
    assert np.all(np.diff(R) > 0)
    if grading > 1:
        assert np.all(np.diff(np.diff(R)) > 0)  # layers thicken outward
    else:
        np.testing.assert_allclose(np.diff(R), h / n_r, rtol=1e-12)


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("mode", [0, 3, 8])
def test_mode_imperfection(pattern, mode):
    ab, amp = 0.6, 0.05
    h = 1 - ab
    m = annulus_mesh(ab, N_THETA, N_R, pattern=pattern)
    p = m.with_imperfection(amp, mode=mode)
    theta = 2 * np.pi * np.arange(N_THETA) / N_THETA
    r_in = np.linalg.norm(p.nodes[p.inner_nodes], axis=1)
    np.testing.assert_allclose(r_in - ab, amp * h * np.cos(mode * theta), atol=1e-14)
    # zero at the outer surface
    np.testing.assert_allclose(np.linalg.norm(p.nodes[p.outer_nodes], axis=1), 1.0, atol=1e-15)
    # purely radial: every node keeps its polar angle
    ang = lambda x: np.arctan2(x[:, 1], x[:, 0])  # noqa: E731
    np.testing.assert_allclose(np.cos(ang(p.nodes) - ang(m.nodes)), 1.0, atol=1e-13)
    # linear decay with the reference radius: δR = amp·h·cos(mθ)·(1 − R)/h
    R = np.linalg.norm(m.nodes, axis=1)
    dR = np.linalg.norm(p.nodes, axis=1) - R
    np.testing.assert_allclose(dR, amp * np.cos(mode * ang(m.nodes)) * (1 - R), atol=1e-14)
    assert np.all(p.element_areas() > 0)
    # the unperturbed mesh is untouched (frozen copy)
    np.testing.assert_allclose(np.linalg.norm(m.nodes[m.inner_nodes], axis=1), ab, rtol=1e-15)


@pytest.mark.parametrize("pattern", PATTERNS)
def test_random_imperfection_seeds(pattern):
    ab, amp = 0.6, 0.05
    h = 1 - ab
    m = annulus_mesh(ab, N_THETA, N_R, pattern=pattern)
    a1 = m.with_imperfection(amp, seed=3)
    a2 = m.with_imperfection(amp, seed=3)
    b = m.with_imperfection(amp, seed=4)
    assert np.array_equal(a1.nodes, a2.nodes)
    assert not np.allclose(a1.nodes, b.nodes)
    d_in = np.linalg.norm(a1.nodes[a1.inner_nodes], axis=1) - ab
    expected = amp * h * np.random.default_rng(3).uniform(-1, 1, N_THETA)
    np.testing.assert_allclose(d_in, expected, atol=1e-14)
    assert np.all(np.abs(d_in) <= amp * h)
    np.testing.assert_allclose(np.linalg.norm(a1.nodes[a1.outer_nodes], axis=1), 1.0, atol=1e-15)
    assert np.all(a1.element_areas() > 0)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(ab=0.6, n_theta=8),
        dict(ab=0.6, n_theta=15),
        dict(ab=0.6, n_theta=24.5),
        dict(ab=0.6, n_r=1),
        dict(ab=0.6, pattern="diagonal"),
        dict(ab=0.6, n_theta=25, pattern="alternating"),
        dict(ab=0.0),
        dict(ab=1.0),
        dict(ab=-0.3),
        dict(ab=1.2),
        dict(ab=float("nan")),
        dict(ab=0.6, grading=0.5),
        dict(ab=0.6, grading=5.0),
        dict(ab=0.6, grading=float("nan")),
    ],
)
def test_bad_inputs_raise(kwargs):
    with pytest.raises(ValueError):
        annulus_mesh(**kwargs)


def test_odd_n_theta_allowed_for_other_patterns():
    for pattern in ("crossed", "one-way"):
        m = annulus_mesh(0.6, 25, 2, pattern=pattern)
        assert np.all(m.element_areas() > 0)
        assert abs(m.element_areas().sum() - polygon_ring_area(25, 0.6, 1.0)) < 1e-13


@pytest.mark.parametrize("kwargs", [dict(amplitude=0.5, mode=2), dict(amplitude=np.nan, mode=2),
                                    dict(amplitude=0.1, mode=-1)])
def test_bad_imperfection_raises(kwargs):
    m = annulus_mesh(0.6, N_THETA, N_R)
    with pytest.raises(ValueError):
        m.with_imperfection(**kwargs)


@pytest.mark.parametrize(
    "ab, n_theta, n_r, grading",
    [(0.9, 64, 16, 2.0), (0.6, 128, 16, 4.0), (0.9, 128, 16, 3.0), (0.95, 16, 2, 1.0)],
)
def test_crossed_thin_layers_valid(ab, n_theta, n_r, grading):
    """Regression: crossed meshes with layers thin compared with the cell width used to put
    the centre node (then at the mid-radius of the arc) outside the quad, so valid inputs raised
    an internal AssertionError; every documented input (n_theta ≥ 16, grading ≤ 4) must give a
    valid mesh with the exact polygon area."""
    m = annulus_mesh(ab, n_theta, n_r, pattern="crossed", grading=grading)
    areas = m.element_areas()
    assert np.all(areas > 0)
    assert abs(areas.sum() - polygon_ring_area(n_theta, ab, 1.0)) < 1e-13
    # the centre node is where the two diagonals of its quad cross (module doc)
    corners = m.nodes[:n_theta * (n_r + 1)].reshape(n_r + 1, n_theta, 2)
    p00, p01 = corners[:-1], corners[1:]
    p10, p11 = np.roll(p00, -1, axis=1), np.roll(p01, -1, axis=1)
    c = m.nodes[n_theta * (n_r + 1):].reshape(n_r, n_theta, 2)
    cross = lambda u, v: u[..., 0] * v[..., 1] - u[..., 1] * v[..., 0]  # noqa: E731
    np.testing.assert_allclose(cross(p11 - p00, c - p00), 0.0, atol=1e-15)
    np.testing.assert_allclose(cross(p01 - p10, c - p10), 0.0, atol=1e-15)


def test_inner_loop_orders_the_inner_surface_counter_clockwise():
    from jaxgrow.mesh import annulus_mesh

    m = annulus_mesh(0.6, n_theta=40, n_r=4)
    loop = m.inner_loop()
    x = m.nodes
    theta = lambda i: np.arctan2(x[i, 1], x[i, 0])  # noqa: E731
    step = np.mod(theta(loop[:, 2]) - theta(loop[:, 0]), 2 * np.pi)
    np.testing.assert_allclose(step, 2 * np.pi / 40, rtol=1e-12)   # next: one cell counter-clockwise
    np.testing.assert_array_equal(loop[:, 1][np.argsort(loop[:, 0])], loop[np.argsort(loop[:, 2]), 0])
    # the lumen-side angle at each node of the reference circle is 180° − 360°/n
    a, b = x[loop[:, 1]] - x[loop[:, 0]], x[loop[:, 2]] - x[loop[:, 0]]
    ang = np.degrees(np.mod(np.arctan2(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0], np.sum(a * b, 1)),
                            2 * np.pi))
    np.testing.assert_allclose(ang, 180 - 360 / 40, atol=1e-9)


@pytest.mark.parametrize("pattern", PATTERNS)
@pytest.mark.parametrize("c", [0.5, 0.875])
def test_angular_clustering(pattern, c):
    m = annulus_mesh(0.6, N_THETA, N_R, pattern=pattern, clustering=c)
    u = annulus_mesh(0.6, N_THETA, N_R, pattern=pattern)
    assert np.array_equal(m.triangles, u.triangles)  # the topology does not depend on c
    th = np.unwrap(np.arctan2(m.nodes[m.inner_nodes, 1], m.nodes[m.inner_nodes, 0]))
    d = np.diff(np.r_[th, th[0] + 2 * np.pi])
    assert np.all(d > 0)
    # cell widths at Θ = 0 and Θ = π: 1 ∓ c times uniform, to O(Δs²) (central values of
    # dΘ/ds = 1 − c cos s over a cell)
    ds = 2 * np.pi / N_THETA
    assert abs(d[0] / ds - (1 - c * np.sin(ds) / ds)) < 1e-12
    assert abs(d[N_THETA // 2] / ds - (1 + c * np.sin(ds) / ds)) < 1e-12
    # the area is that of the polygon rings with these angles: Σ ½(R₂² − R₁²) sin Δθ
    areas = m.element_areas()
    assert np.all(areas > 0)
    assert abs(areas.sum() - 0.5 * (1 - 0.36) * np.sin(d).sum()) < 1e-13
    assert m.clustering == c


def test_dimple_imperfection():
    m = annulus_mesh(0.6, N_THETA, N_R, clustering=0.5)
    amp, w = 0.05, 0.2
    p = m.with_imperfection(amp, width=w)
    R0 = np.linalg.norm(m.nodes[m.inner_nodes], axis=1)
    R1 = np.linalg.norm(p.nodes[p.inner_nodes], axis=1)
    th = np.arctan2(m.nodes[m.inner_nodes, 1], m.nodes[m.inner_nodes, 0])
    np.testing.assert_allclose(R1 - R0, amp * 0.4 * np.exp(-(th / w) ** 2), atol=1e-15)
    assert abs(R1[0] - R0[0] - amp * 0.4) < 1e-15  # the groove's depth at Θ = 0
    # the outer surface does not move; angles do not change
    np.testing.assert_allclose(p.nodes[p.outer_nodes], m.nodes[m.outer_nodes], atol=1e-15)
    np.testing.assert_allclose(np.arctan2(p.nodes[:, 1], p.nodes[:, 0]),
                               np.arctan2(m.nodes[:, 1], m.nodes[:, 0]), atol=1e-14)


@pytest.mark.parametrize("kwargs,msg", [(dict(clustering=0.95), "clustering"),
                                        (dict(clustering=-0.1), "clustering"),
                                        (dict(clustering=float("nan")), "clustering")])
def test_bad_clustering_raises(kwargs, msg):
    with pytest.raises(ValueError, match=msg):
        annulus_mesh(0.6, N_THETA, N_R, **kwargs)


def test_bad_dimple_raises():
    m = annulus_mesh(0.6, N_THETA, N_R)
    with pytest.raises(ValueError, match="width"):
        m.with_imperfection(0.01, width=0.0)
    with pytest.raises(ValueError, match="not both"):
        m.with_imperfection(0.01, mode=2, width=0.1)


# ----------------------------------------------------------------------------- banded meshes


@pytest.mark.parametrize("levels", [0, 1, 2])
def test_banded_mesh_areas_rings_and_counts(levels):
    """Every triangle is counter-clockwise; the areas sum to the exact area between the outer
    n_theta-gon and the inner (n_theta·2^levels)-gon; each ring's nodes lie on its radius with
    the counts halving outward; Euler's relation V − E + F = 0 holds for the annulus."""
    from jaxgrow.mesh import banded_annulus_mesh

    n, ab = 64, 0.6
    m = banded_annulus_mesh(ab, n, levels, band_layers=3)
    assert m.is_banded and not annulus_mesh(ab, n, 4).is_banded
    a = m.element_areas()
    assert np.all(a > 0)
    n_in = n * 2 ** levels
    exact = 0.5 * n * np.sin(2 * np.pi / n) - 0.5 * n_in * np.sin(2 * np.pi / n_in) * ab**2
    assert abs(a.sum() - exact) < 1e-12
    counts = np.asarray(m.ring_counts)
    assert counts[0] == n_in and counts[-1] == n and m.n_nodes == counts.sum()
    assert set(counts[:-1] // counts[1:]) <= {1, 2}
    assert m.layer_radii()[0] == ab and m.layer_radii()[-1] == 1.0
    r = np.linalg.norm(m.nodes, axis=1)
    ring = np.repeat(np.arange(counts.size), counts)
    np.testing.assert_allclose(r, m.layer_radii()[ring], rtol=1e-13)
    edges = {tuple(sorted(e)) for t in m.triangles for e in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2]))}
    assert m.n_nodes - len(edges) + m.n_elements == 0
    # each element's layer: its nodes lie on rings layer and layer + 1
    rings_of = ring[m.triangles]
    assert np.all(rings_of.min(1) == m.element_layer) and np.all(rings_of.max(1) == m.element_layer + 1)
    assert m.inner_nodes.size == n_in and m.outer_nodes.size == n


def test_banded_mesh_boundary_loops_match_the_triangles():
    """The boundary edges (edges of one triangle only) are exactly the inner and outer loops."""
    from jaxgrow.mesh import banded_annulus_mesh

    m = banded_annulus_mesh(0.7, 32, 2, band_layers=1, aspect=0.5)
    c = Counter(tuple(sorted(e)) for t in m.triangles for e in ((t[0], t[1]), (t[1], t[2]), (t[0], t[2])))
    boundary = {e for e, k in c.items() if k == 1}
    loops = {tuple(sorted(e)) for e in np.concatenate([m.inner_edges, m.outer_edges])}
    assert boundary == loops
    # the inner loop runs clockwise (material on the left), the outer counter-clockwise
    xi = m.nodes[m.inner_edges[:, 0]]
    xo = m.nodes[m.outer_edges[:, 0]]
    assert shoelace(xi) < 0 < shoelace(xo)


def test_banded_outer_aspect_sets_only_the_outer_band():
    """outer_aspect changes the outer band's layers and nothing inside it: thin cells at the
    inner surface (aspect 0.25) with square ones outside cost far fewer rings than thin cells
    everywhere. The outer band's layer count follows the geometric rule
    m = round(ln(B / R_t) / ln(1 + 2π·aspect/n_theta)), R_t its inner radius."""
    from jaxgrow.mesh import banded_annulus_mesh

    n, L, K = 64, 2, 4
    thin = banded_annulus_mesh(0.6, n, L, band_layers=K, aspect=0.25)
    mixed = banded_annulus_mesh(0.6, n, L, band_layers=K, aspect=0.25, outer_aspect=1.0)
    k = L * (K + 1)  # rings up to the last transition, the same in both
    np.testing.assert_array_equal(thin.ring_radii[: k + 1], mixed.ring_radii[: k + 1])
    r_t = mixed.ring_radii[k]
    for mesh, a in ((thin, 0.25), (mixed, 1.0)):
        m = len(mesh.ring_radii) - 1 - k
        assert m == round(np.log(1.0 / r_t) / np.log(1.0 + 2 * np.pi * a / n))
        assert mesh.ring_radii[-1] == 1.0
    def ngon(k, r):  # area of a regular k-gon of circumradius r
        return 0.5 * k * np.sin(2 * np.pi / k) * r**2
    assert np.isclose(mixed.element_areas().sum(), ngon(n, 1.0) - ngon(n * 2**L, 0.6), rtol=1e-12)
    # the first layer is aspect × the inner angular cell: 0.25 · 2πA/(n·2^L)
    assert np.isclose(mixed.ring_radii[1] - 0.6, 0.25 * 2 * np.pi * 0.6 / (n * 2**L), rtol=1e-12)


def test_banded_random_imperfection_is_the_structured_one_interpolated():
    """At the outer count's angles the inner surface moves exactly as on annulus_mesh with
    the same seed; in between it is the linear interpolation (no extra roughness)."""
    from jaxgrow.mesh import banded_annulus_mesh

    n, ab, amp = 32, 0.6, 0.05
    b = banded_annulus_mesh(ab, n, 2, band_layers=1, aspect=0.5)
    s = annulus_mesh(ab, n, 4)
    rb = np.linalg.norm(b.with_imperfection(amp, seed=3).nodes[b.inner_nodes], axis=1)
    rs = np.linalg.norm(s.with_imperfection(amp, seed=3).nodes[s.inner_nodes], axis=1)
    np.testing.assert_allclose(rb[::4], rs, atol=1e-14)
    np.testing.assert_allclose(rb[2::4], 0.5 * (rs + np.roll(rs, -1)), atol=1e-14)
    assert np.all(b.with_imperfection(amp, seed=3).element_areas() > 0)


@pytest.mark.parametrize("kwargs", [dict(n_theta=15), dict(n_theta=17), dict(levels=5), dict(levels=-1),
                                    dict(band_layers=0), dict(aspect=0.1), dict(outer_aspect=5.0),
                                    dict(ab=1.0),
                                    dict(ab=0.95, levels=3, band_layers=8)])
def test_banded_mesh_bad_inputs_raise(kwargs):
    from jaxgrow.mesh import banded_annulus_mesh

    args = dict(ab=0.6, n_theta=32, levels=1) | kwargs
    with pytest.raises(ValueError):
        banded_annulus_mesh(**args)


def test_structured_only_tools_refuse_a_banded_mesh():
    """Geometry rebuilt from (n_theta, n_r, grading) would be wrong on a banded mesh: refused."""
    import jaxgrow as jg
    from jaxgrow.equilibrium import reference_nodes
    from jaxgrow.mesh import banded_annulus_mesh

    tube = jg.ConfinedTube(banded_annulus_mesh(0.6, 32, 1, band_layers=1, aspect=0.5))
    with pytest.raises(ValueError, match="banded"):
        reference_nodes(tube, 0.6)
    np.testing.assert_allclose(reference_nodes(jg.ConfinedTube(annulus_mesh(0.6, 32, 4)), 0.6),
                               annulus_mesh(0.6, 32, 4).nodes, atol=1e-14)
