"""P1 element energy and sparse block assembly (jaxgrow.energy)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow.energy import (
    block_pattern,
    deformation_gradients,
    element_energies,
    element_energies_u,
    element_energy,
    element_energy_u,
    element_geometry,
    element_hessians,
    element_hessians_u,
)
from jaxgrow.material import grown_energy_density
from jaxgrow.mesh import annulus_mesh

MU, KAPPA = 1.0, 50.0

# jitted once (eager autodiff of vmapped code dispatches op by op and is slow on the CPU)
energies_jit = jax.jit(element_energies)
hessians_jit = jax.jit(element_hessians)
energies_u_jit = jax.jit(element_energies_u)
hessians_u_jit = jax.jit(element_hessians_u)


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def random_triangle_cases(seed, n):
    """n random non-degenerate CCW reference triangles in the annulus, a mildly deformed current
    configuration, anisotropic growth (g_r ≠ g_θ)."""
    rng = np.random.default_rng(seed)
    cases = []
    while len(cases) < n:
        c = rng.uniform(0.4, 0.9) * np.array([np.cos(t := rng.uniform(0, 2 * np.pi)), np.sin(t)])
        X = c + 0.1 * rng.standard_normal((3, 2))
        d1, d2 = X[1] - X[0], X[2] - X[0]
        det = d1[0] * d2[1] - d1[1] * d2[0]
        if abs(det) < 2e-3:
            continue
        if det < 0:
            X = X[[0, 2, 1]]
        x = X @ (np.eye(2) + 0.15 * rng.standard_normal((2, 2))).T + 0.01 * rng.standard_normal((3, 2))
        dx1, dx2 = x[1] - x[0], x[2] - x[0]
        if dx1[0] * dx2[1] - dx1[1] * dx2[0] < 0.3 * abs(det):
            continue
        g_r, g_t = rng.uniform(0.9, 1.3, 2)
        cases.append((X, x, g_r, g_t))
    return cases


def one_element(X, x, g_r, g_t):
    geom = element_geometry(jnp.asarray(X), jnp.array([[0, 1, 2]]))
    args = (geom.dm_inv[0], geom.area[0], geom.e_r[0], jnp.asarray(g_r), jnp.asarray(g_t), MU, KAPPA)
    f = jax.jit(lambda v: element_energy(v.reshape(3, 2), *args))
    return f, geom


CASES = random_triangle_cases(0, 4)


def test_element_geometry_matches_direct_formulas():
    for X, _, _, _ in CASES:
        geom = element_geometry(jnp.asarray(X), jnp.array([[0, 1, 2]]))
        dm = np.stack([X[1] - X[0], X[2] - X[0]], axis=-1)
        np.testing.assert_allclose(geom.dm_inv[0], np.linalg.inv(dm), rtol=1e-12)
        assert float(geom.area[0]) == pytest.approx(0.5 * np.linalg.det(dm), rel=1e-12)
        cen = X.mean(0)
        assert float(geom.radius[0]) == pytest.approx(np.hypot(*cen), rel=1e-14)
        np.testing.assert_allclose(geom.e_r[0], cen / np.hypot(*cen), rtol=1e-14)


def test_element_energy_matches_definition():
    """|T|·det G·W(F G⁻¹) with F from NumPy (Ds Dm⁻¹) and growth in the centroid polar frame."""
    for X, x, g_r, g_t in CASES:
        f, geom = one_element(X, x, g_r, g_t)
        F = np.stack([x[1] - x[0], x[2] - x[0]], -1) @ np.linalg.inv(np.stack([X[1] - X[0], X[2] - X[0]], -1))
        cen = X.mean(0)
        e_r = cen / np.hypot(*cen)
        psi = grown_energy_density(jnp.asarray(F), jnp.asarray(g_r), jnp.asarray(g_t), jnp.asarray(e_r), MU, KAPPA)
        area = 0.5 * np.linalg.det(np.stack([X[1] - X[0], X[2] - X[0]], -1))
        assert float(f(jnp.asarray(x.ravel()))) == pytest.approx(area * float(psi), rel=1e-12)


@pytest.mark.parametrize("case", range(len(CASES)))
def test_gradient_and_hessian_by_finite_differences(case):
    X, x, g_r, g_t = CASES[case]
    f, geom = one_element(X, x, g_r, g_t)
    grad = jax.jit(jax.grad(f))
    v = jnp.asarray(x.ravel())
    h = 1e-6
    eye = np.eye(6)
    fd_g = np.array([(f(v + h * eye[k]) - f(v - h * eye[k])) / (2 * h) for k in range(6)])
    g = np.asarray(grad(v))
    np.testing.assert_allclose(g, fd_g, rtol=1e-6, atol=1e-6 * np.abs(g).max())
    fd_h = np.stack([(grad(v + h * eye[k]) - grad(v - h * eye[k])) / (2 * h) for k in range(6)], axis=1)
    H = np.asarray(hessians_jit(jnp.asarray(x), jnp.array([[0, 1, 2]]), geom,
                                    jnp.array([g_r]), jnp.array([g_t]), MU, KAPPA)[0])
    np.testing.assert_allclose(H, fd_h, rtol=1e-6, atol=1e-6 * np.abs(H).max())
    np.testing.assert_allclose(H, H.T, atol=1e-10 * np.abs(H).max())
    # second-order FD of the energy alone (independent of jax.grad) for a few entries
    h2 = 1e-4
    for a, b in [(0, 0), (1, 4), (5, 2)]:
        ea, eb = h2 * eye[a], h2 * eye[b]
        fd = (f(v + ea + eb) - f(v + ea - eb) - f(v - ea + eb) + f(v - ea - eb)) / (4 * h2 * h2)
        assert float(fd) == pytest.approx(H[a, b], rel=1e-4, abs=1e-5 * np.abs(H).max())


def mesh_setup(pattern="crossed", ab=0.6):
    m = annulus_mesh(ab, 16, 2, pattern=pattern, grading=1.0)
    X = jnp.asarray(m.nodes)
    tris = jnp.asarray(m.triangles)
    return m, X, tris, element_geometry(X, tris)


def test_affine_map_gives_uniform_deformation_gradient():
    m, X, tris, geom = mesh_setup()
    M = np.array([[1.2, 0.3], [-0.1, 0.9]])
    x = X @ M.T + jnp.array([0.2, -0.5])
    F = deformation_gradients(x, tris, geom)
    np.testing.assert_allclose(F, np.broadcast_to(M, F.shape), atol=1e-12)
    np.testing.assert_allclose(geom.area, m.element_areas(), rtol=1e-12)


@pytest.mark.parametrize("g", [1.0, 1.17, 0.85])
def test_free_isotropic_growth_is_stress_free(g):
    m, X, tris, geom = mesh_setup()
    E = m.n_elements
    ones = jnp.ones(E)
    e = energies_jit(g * X, tris, geom, g * ones, g * ones, MU, KAPPA)
    assert float(jnp.max(jnp.abs(e))) < 1e-14
    # a rigid motion on top of free growth stays stress free
    Q = jnp.asarray(rot(0.4))
    e2 = energies_jit(g * X @ Q.T + 0.3, tris, geom, g * ones, g * ones, MU, KAPPA)
    assert float(jnp.max(jnp.abs(e2))) < 1e-13
    # but the undeformed body under growth g ≠ 1 is not
    if g != 1.0:
        assert float(jnp.sum(energies_jit(X, tris, geom, g * ones, g * ones, MU, KAPPA))) > 1e-3


def test_uniform_stretch_energy_closed_form():
    """x = diag(λ, 1/λ) X, no growth: total energy = π-polygon area · μ/2 (λ² + λ⁻² − 2)."""
    m, X, tris, geom = mesh_setup()
    lam = 1.15
    ones = jnp.ones(m.n_elements)
    e = energies_jit(X * jnp.array([lam, 1 / lam]), tris, geom, ones, ones, MU, KAPPA)
    area = m.element_areas().sum()
    assert float(jnp.sum(e)) == pytest.approx(area * 0.5 * MU * (lam**2 + lam**-2 - 2), rel=1e-12)


def test_rigid_rotation_invariance_of_total_energy():
    m, X, tris, geom = mesh_setup()
    rng = np.random.default_rng(11)
    x = X + 0.01 * jnp.asarray(rng.standard_normal(X.shape))
    g_r = jnp.asarray(rng.uniform(1.0, 1.2, m.n_elements))
    g_t = jnp.asarray(rng.uniform(0.9, 1.1, m.n_elements))
    e0 = energies_jit(x, tris, geom, g_r, g_t, MU, KAPPA)
    assert float(jnp.sum(e0)) > 1e-4
    for phi in (0.3, 2.5):
        xq = x @ jnp.asarray(rot(phi)).T + jnp.array([0.7, -0.2])
        eq = energies_jit(xq, tris, geom, g_r, g_t, MU, KAPPA)
        np.testing.assert_allclose(eq, e0, rtol=1e-10, atol=1e-15)


def dense_assembly(n_dofs, families, blocks, shift):
    K = np.zeros((n_dofs, n_dofs))
    for conn, blk in zip(families, blocks):
        for nodes, b in zip(np.asarray(conn), np.asarray(blk)):
            dofs = [2 * n + d for n in nodes for d in range(2)]
            for a, ia in enumerate(dofs):
                for c, ic in enumerate(dofs):
                    K[ia, ic] += b[a, c]
    K[np.diag_indices(n_dofs)] += shift
    return K


@pytest.mark.parametrize("pattern", ["crossed", "alternating"])
def test_block_pattern_matches_dense_numpy_loop(pattern):
    m, X, tris, geom = mesh_setup(pattern)
    rng = np.random.default_rng(12)
    x = X + 0.01 * jnp.asarray(rng.standard_normal(X.shape))
    ones = jnp.ones(m.n_elements)
    H_el = hessians_jit(x, tris, geom, 1.1 * ones, 1.05 * ones, MU, KAPPA)
    # a second block family: 2×2 nodal blocks on the outer nodes (as a wall term would give)
    wall_conn = m.outer_nodes[:, None]
    H_wall = jnp.asarray(rng.standard_normal((len(wall_conn), 2, 2)))
    pat = block_pattern([m.triangles, wall_conn], m.n_nodes)
    assert pat.n_dofs == m.n_dofs
    vals = pat.assemble([H_el, H_wall], diagonal_shift=0.25)
    K = pat.to_scipy(vals).toarray()
    Kd = dense_assembly(m.n_dofs, [m.triangles, wall_conn], [H_el, H_wall], 0.25)
    np.testing.assert_allclose(K, Kd, rtol=1e-13, atol=1e-12 * np.abs(Kd).max())
    # element Hessians alone assemble to the Hessian of the total energy (autodiff, dense)
    total = lambda v: jnp.sum(element_energies(v.reshape(-1, 2), tris, geom, 1.1 * ones, 1.05 * ones, MU, KAPPA))  # noqa: E731
    Hd = jax.jit(jax.hessian(total))(x.ravel())
    K1 = pat.to_scipy(pat.assemble([H_el, jnp.zeros_like(H_wall)])).toarray()
    np.testing.assert_allclose(K1, Hd, rtol=1e-10, atol=1e-10 * np.abs(Hd).max())
    # pattern: unique, row-major sorted coordinates; nnz equals the structural nonzeros
    keys = pat.rows.astype(np.int64) * pat.n_dofs + pat.cols
    assert np.all(np.diff(keys) > 0)
    struct = (dense_assembly(m.n_dofs, [m.triangles, wall_conn],
                             [np.ones((m.n_elements, 6, 6)), np.ones((len(wall_conn), 2, 2))], 1.0) != 0)
    assert pat.nnz == int(struct.sum())
    assert np.all(struct[pat.rows, pat.cols])


def test_block_pattern_diagonal_map():
    m, X, tris, geom = mesh_setup("alternating")
    pat = block_pattern([m.triangles], m.n_nodes)
    assert pat.diag.shape == (m.n_dofs,)
    np.testing.assert_array_equal(pat.rows[pat.diag], np.arange(m.n_dofs))
    np.testing.assert_array_equal(pat.cols[pat.diag], np.arange(m.n_dofs))
    # a pure diagonal shift assembles to shift·I
    zero = jnp.zeros((m.n_elements, 6, 6))
    K = pat.to_scipy(pat.assemble([zero], diagonal_shift=3.0)).toarray()
    np.testing.assert_array_equal(K, 3.0 * np.eye(m.n_dofs))
    # every diagonal entry is present even for a node no block touches
    pat2 = block_pattern([np.array([[0, 1, 2]])], 5)
    np.testing.assert_array_equal(pat2.rows[pat2.diag], np.arange(10))
    np.testing.assert_array_equal(pat2.cols[pat2.diag], np.arange(10))
    assert pat2.nnz == 36 + 4


def test_displacement_form_equals_position_form():
    """element_*_u(u) ≡ element_*(X + u): same energies and Hessians (mesh, anisotropic growth)."""
    m, X, tris, geom = mesh_setup()
    rng = np.random.default_rng(13)
    u = 0.02 * jnp.asarray(rng.standard_normal(X.shape))
    g_r = jnp.asarray(rng.uniform(1.0, 1.2, m.n_elements))
    g_t = jnp.asarray(rng.uniform(0.9, 1.1, m.n_elements))
    e_x = energies_jit(X + u, tris, geom, g_r, g_t, MU, KAPPA)
    e_u = energies_u_jit(u, tris, geom, g_r, g_t, MU, KAPPA)
    np.testing.assert_allclose(e_u, e_x, rtol=1e-10, atol=1e-15)
    H_x = hessians_jit(X + u, tris, geom, g_r, g_t, MU, KAPPA)
    H_u = hessians_u_jit(u, tris, geom, g_r, g_t, MU, KAPPA)
    np.testing.assert_allclose(H_u, H_x, rtol=1e-9, atol=1e-9 * float(jnp.abs(H_x).max()))
    # zero displacement under g = 1 is stress free
    ones = jnp.ones(m.n_elements)
    assert float(jnp.max(jnp.abs(energies_u_jit(jnp.zeros_like(X), tris, geom, ones, ones, MU, KAPPA)))) < 1e-15


def test_displacement_form_gradient_is_accurate_for_small_elements():
    """Nodal forces of a tiny element (ℓ = 1e-5) far from the origin under a tiny strain
    (F = I + 1e-6 M) against the closed form f = |T| P Dm⁻ᵀ, P = μ(F − F⁻ᵀ) + κ ln J F⁻ᵀ.
    The displacement form is accurate to round-off; the position form loses ~ε|x|/ℓ (≈1e-5
    relative here), which this tolerance would reject."""
    ell, eps = 1e-5, 1e-6
    X = np.array([[0.8, 0.5], [0.8 + ell, 0.5], [0.8 + 0.3 * ell, 0.5 + ell]])
    M = np.array([[0.3, -0.7], [0.2, 0.5]])
    u = eps * X @ M.T
    geom = element_geometry(jnp.asarray(X), jnp.array([[0, 1, 2]]))
    args = (geom.dm_inv[0], geom.area[0], geom.e_r[0], jnp.asarray(1.0), jnp.asarray(1.0), MU, KAPPA)
    g_u = jax.grad(lambda v: element_energy_u(v.reshape(3, 2), *args))(jnp.asarray(u.ravel()))
    F = np.eye(2) + eps * M
    FiT = np.linalg.inv(F).T
    P = MU * (F - FiT) + KAPPA * np.log(np.linalg.det(F)) * FiT
    dm = np.stack([X[1] - X[0], X[2] - X[0]], -1)
    G = 0.5 * np.linalg.det(dm) * P @ np.linalg.inv(dm).T
    ref = np.concatenate([-(G[:, 0] + G[:, 1]), G[:, 0], G[:, 1]])
    assert np.abs(np.asarray(g_u) - ref).max() <= 1e-8 * np.abs(ref).max()


@pytest.mark.parametrize("case", range(len(CASES)))
def test_displacement_form_used_by_the_model_by_finite_differences(case):
    """element_energy_u / element_hessians_u (what ConfinedTube assembles) against central
    finite differences of the energy itself: gradient and Hessian to 1e-6 relative."""
    from jaxgrow.energy import element_energy_u, element_hessians_u

    X, x, g_r, g_t = CASES[case]
    geom = element_geometry(jnp.asarray(X), jnp.array([[0, 1, 2]]))
    args = (geom.dm_inv[0], geom.area[0], geom.e_r[0], jnp.asarray(g_r), jnp.asarray(g_t), MU, KAPPA)
    f = jax.jit(lambda v: element_energy_u(v.reshape(3, 2), *args))
    grad = jax.jit(jax.grad(f))
    v = jnp.asarray((x - X).ravel())
    h, eye = 1e-6, np.eye(6)
    fd_g = np.array([(f(v + h * eye[k]) - f(v - h * eye[k])) / (2 * h) for k in range(6)])
    g = np.asarray(grad(v))
    np.testing.assert_allclose(g, fd_g, rtol=1e-6, atol=1e-6 * np.abs(g).max())
    H = np.asarray(element_hessians_u(jnp.asarray(x - X), jnp.array([[0, 1, 2]]), geom,
                                      jnp.array([g_r]), jnp.array([g_t]), MU, KAPPA)[0])
    fd_gh = np.stack([(grad(v + h * eye[k]) - grad(v - h * eye[k])) / (2 * h) for k in range(6)], 1)
    np.testing.assert_allclose(H, fd_gh, rtol=1e-6, atol=1e-6 * np.abs(H).max())
    h2 = 1e-4  # second differences of the energy alone, independent of jax.grad (O(h²) error)
    fd_h = np.empty((6, 6))
    for a in range(6):
        for b in range(6):
            ea, eb = h2 * eye[a], h2 * eye[b]
            fd_h[a, b] = (f(v + ea + eb) - f(v + ea - eb) - f(v - ea + eb) + f(v - ea - eb)) / (4 * h2 * h2)
    np.testing.assert_allclose(H, fd_h, rtol=1e-4, atol=1e-5 * np.abs(H).max())


# ------------------------------------------------------------------ quad mean dilatation
from jaxgrow.energy import pair_triangles, quad_energies_u, quad_hessians_u  # noqa: E402
from jaxgrow.mesh import banded_annulus_mesh  # noqa: E402


@pytest.mark.parametrize("pattern", ["alternating", "one-way"])
def test_pair_triangles_rebuilds_each_quads_two_triangles(pattern):
    mesh = annulus_mesh(0.6, 16, 3, pattern=pattern)
    quads, local, elements = pair_triangles(mesh.triangles)
    assert quads.shape == (48, 4) and np.all(elements[:, 1] - elements[:, 0] == 48)
    for k in range(2):
        rebuilt = np.take_along_axis(quads, local[:, k], axis=1)
        assert np.array_equal(rebuilt, mesh.triangles[elements[:, k]])
    # four distinct corners, which are the quad's (i, j), (i+1, j), (i, j+1), (i+1, j+1)
    assert np.all([len(set(q)) == 4 for q in quads])


def test_pair_triangles_refuses_a_mesh_without_quad_pairs():
    with pytest.raises(ValueError, match="do not pair"):
        pair_triangles(banded_annulus_mesh(0.6, 64, levels=1).triangles)


def _quad_case(seed, affine):
    """A 32×4 annulus, a deformation (affine, or affine plus a random nodal one) and a mildly
    anisotropic per-element growth."""
    rng = np.random.default_rng(seed)
    mesh = annulus_mesh(0.6, 32, 4)
    X = mesh.nodes
    A = np.array([[0.04, -0.02], [0.03, -0.05]])
    u = X @ A.T + (0 if affine else 0.004 * rng.standard_normal(X.shape))
    E = mesh.n_elements
    g_r, g_t = 1.0 + 0.05 * rng.random(E), 1.0 + 0.05 * rng.random(E)
    return mesh, jnp.asarray(u), element_geometry(jnp.asarray(X), mesh.triangles), g_r, g_t


def test_quad_energy_equals_element_energy_for_a_uniform_dilatation():
    """Where both triangles of every quad have the same J/det G (an affine map with isotropic
    growth uniform per quad), the mean-dilatation energy is the per-triangle one."""
    mesh, u, geom, _, _ = _quad_case(0, affine=True)
    quads, local, elements = pair_triangles(mesh.triangles)
    g = np.tile(1.0 + 0.05 * np.random.default_rng(1).random(len(quads)), 2)
    assert np.array_equal(g[elements[:, 0]], g[elements[:, 1]])  # shared by a quad's triangles
    e_el = element_energies_u(u, mesh.triangles, geom, g, g, MU, 3e4)
    e_q = quad_energies_u(u, quads, local, elements, geom, g, g, MU, 3e4)
    per_quad = np.asarray(e_el)[elements].sum(axis=1)
    np.testing.assert_allclose(np.asarray(e_q), per_quad, rtol=1e-12, atol=1e-14)


def test_quad_energy_definition_and_difference_from_elements():
    """The quad energy against its definition written with NumPy (shear part per triangle,
    κ/2 V (ln(v/V))² per quad), for a non-affine state, where it differs from the per-triangle
    volumetric energy."""
    mesh, u, geom, g_r, g_t = _quad_case(2, affine=False)
    quads, local, elements = pair_triangles(mesh.triangles)
    kappa = 3e4
    e_q = np.asarray(quad_energies_u(u, quads, local, elements, geom, g_r, g_t, MU, kappa))
    shear = np.asarray(element_energies_u(u, mesh.triangles, geom, g_r, g_t, MU, 0.0))
    F = np.asarray(deformation_gradients(jnp.asarray(mesh.nodes) + u, mesh.triangles, geom))
    a = np.asarray(geom.area)
    v = a * np.linalg.det(F)
    V = a * g_r * g_t
    vq, Vq = v[elements].sum(1), V[elements].sum(1)
    expected = shear[elements].sum(1) + 0.5 * kappa * Vq * np.log(vq / Vq) ** 2
    np.testing.assert_allclose(e_q, expected, rtol=1e-9)
    e_el = np.asarray(element_energies_u(u, mesh.triangles, geom, g_r, g_t, MU, kappa))
    assert np.sum(e_el) > np.sum(e_q) * (1 + 1e-3)  # the per-triangle constraint is stiffer


def test_quad_hessian_by_finite_differences_of_the_gradient():
    mesh, u, geom, g_r, g_t = _quad_case(3, affine=False)
    quads, local, elements = pair_triangles(mesh.triangles)
    h = np.asarray(quad_hessians_u(u, quads, local, elements, geom, g_r, g_t, MU, KAPPA))
    total = lambda uu: jnp.sum(quad_energies_u(uu, quads, local, elements, geom, g_r, g_t,  # noqa: E731
                                               MU, KAPPA))
    grad = jax.jit(jax.grad(total))
    q = 5
    nodes = quads[q]
    pattern = block_pattern([quads], mesh.n_nodes)
    H = pattern.to_scipy(pattern.assemble([jnp.asarray(h)])).toarray()
    eps = 1e-6
    for a in range(4):
        for d in range(2):
            du = np.zeros(u.shape)
            du[nodes[a], d] = eps
            col = (np.asarray(grad(u + du)) - np.asarray(grad(u - du))).ravel() / (2 * eps)
            dof = 2 * nodes[a] + d
            np.testing.assert_allclose(H[:, dof], col, rtol=1e-5, atol=1e-6 * np.abs(col).max())


def test_quad_energy_is_infinite_for_an_inverted_triangle():
    mesh, u, geom, g_r, g_t = _quad_case(4, affine=False)
    quads, local, elements = pair_triangles(mesh.triangles)
    a, b, c = mesh.triangles[elements[7, 1]]
    X = mesh.nodes
    u = np.array(u)
    u[a] = (X[b] + u[b]) + (X[c] + u[c]) - 2 * X[a] - u[a]  # x_a reflected through bc's midpoint
    e = np.asarray(quad_energies_u(jnp.asarray(u), quads, local, elements, geom, g_r, g_t, MU,
                                   KAPPA))
    assert np.isinf(e[7]) and np.isfinite(np.delete(e, [q for q in range(len(quads))
                                                        if a in quads[q]])).all()
