"""Grown neo-Hookean material (jaxgrow.material) against closed forms, autodiff and invariances."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow.material import (
    cauchy_stress,
    growth_tensor,
    grown_energy_density,
    neo_hookean,
    von_mises,
)

MU, KAPPA = 1.3, 70.0


def rot(phi):
    c, s = np.cos(phi), np.sin(phi)
    return np.array([[c, -s], [s, c]])


def random_F(rng, n):
    """n well-conditioned deformation gradients with det > 0."""
    F = np.eye(2) + 0.3 * rng.standard_normal((n, 2, 2))
    F[np.linalg.det(F) <= 0.2] = np.eye(2)
    return F


def w_numpy(Fe, mu, kappa):
    """Independent NumPy evaluation of W = μ/2(I1 − 3 − 2 ln J) + κ/2 (ln J)², I1 = |Fe|² + 1."""
    J = np.linalg.det(Fe)
    I1 = np.sum(Fe**2) + 1.0
    return 0.5 * mu * (I1 - 3 - 2 * np.log(J)) + 0.5 * kappa * np.log(J) ** 2


def test_neo_hookean_matches_numpy():
    rng = np.random.default_rng(0)
    for F in random_F(rng, 10):
        assert float(neo_hookean(jnp.asarray(F), MU, KAPPA)) == pytest.approx(w_numpy(F, MU, KAPPA), rel=1e-13)


def test_growth_tensor_spectral_form():
    rng = np.random.default_rng(1)
    phi = rng.uniform(0, 2 * np.pi, 5)
    e_r = np.stack([np.cos(phi), np.sin(phi)], -1)
    g_r, g_t = rng.uniform(0.8, 1.5, 5), rng.uniform(0.8, 1.5, 5)
    G = np.asarray(growth_tensor(jnp.asarray(g_r), jnp.asarray(g_t), jnp.asarray(e_r)))
    for k in range(5):
        Q = rot(phi[k])
        np.testing.assert_allclose(G[k], Q @ np.diag([g_r[k], g_t[k]]) @ Q.T, atol=1e-15)
    # isotropic growth is g·I whatever the frame
    Giso = growth_tensor(jnp.asarray(g_r), jnp.asarray(g_r), jnp.asarray(e_r))
    np.testing.assert_allclose(Giso, g_r[:, None, None] * np.eye(2), atol=1e-15)


@pytest.mark.parametrize("g_r, g_t, phi", [(1.2, 1.2, 0.0), (1.2, 1.2, 0.7), (1.3, 0.9, 0.0), (1.3, 0.9, 2.1),
                                          (0.7, 1.6, -1.0)])
def test_stress_free_growth(g_r, g_t, phi):
    """F = G gives Fe = I: zero energy and zero Cauchy stress (isotropic and anisotropic G)."""
    e_r = jnp.array([np.cos(phi), np.sin(phi)])
    G = growth_tensor(jnp.asarray(g_r), jnp.asarray(g_t), e_r)
    psi = grown_energy_density(G, jnp.asarray(g_r), jnp.asarray(g_t), e_r, MU, KAPPA)
    assert abs(float(psi)) < 1e-14
    sigma, szz = cauchy_stress(G, jnp.asarray(g_r), jnp.asarray(g_t), e_r, MU, KAPPA)
    np.testing.assert_allclose(sigma, 0.0, atol=1e-13)
    assert abs(float(szz)) < 1e-13
    # and stress-free growth is a minimum: the gradient in F vanishes
    dpsi = jax.grad(grown_energy_density)(G, jnp.asarray(g_r), jnp.asarray(g_t), e_r, MU, KAPPA)
    np.testing.assert_allclose(dpsi, 0.0, atol=1e-13)


def test_grown_energy_matches_numpy():
    """det(G)·W(F G⁻¹) with NumPy inverses and the spectral G = Q diag(g_r, g_θ) Qᵀ."""
    rng = np.random.default_rng(2)
    for F in random_F(rng, 8):
        phi = rng.uniform(0, 2 * np.pi)
        g_r, g_t = rng.uniform(0.8, 1.4, 2)
        Q = rot(phi)
        G = Q @ np.diag([g_r, g_t]) @ Q.T
        expected = g_r * g_t * w_numpy(F @ np.linalg.inv(G), MU, KAPPA)
        got = grown_energy_density(jnp.asarray(F), jnp.asarray(g_r), jnp.asarray(g_t),
                                   jnp.array([np.cos(phi), np.sin(phi)]), MU, KAPPA)
        assert float(got) == pytest.approx(expected, rel=1e-12)


def test_cauchy_stress_equals_autodiff():
    """σ = (1/J) (∂W/∂Fe) Feᵀ with ∂W/∂Fe from jax.grad."""
    rng = np.random.default_rng(3)
    for F in random_F(rng, 8):
        phi = rng.uniform(0, 2 * np.pi)
        g_r, g_t = rng.uniform(0.8, 1.4, 2)
        e_r = jnp.array([np.cos(phi), np.sin(phi)])
        G = np.asarray(growth_tensor(jnp.asarray(g_r), jnp.asarray(g_t), e_r))
        Fe = jnp.asarray(F @ np.linalg.inv(G))
        P = jax.grad(neo_hookean)(Fe, MU, KAPPA)
        J = jnp.linalg.det(Fe)
        expected = P @ Fe.T / J
        sigma, _ = cauchy_stress(jnp.asarray(F), jnp.asarray(g_r), jnp.asarray(g_t), e_r, MU, KAPPA)
        np.testing.assert_allclose(sigma, expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(sigma, sigma.T, atol=1e-12)  # balance of angular momentum


def test_cauchy_stress_matches_3d_plane_strain():
    """In-plane σ and σ_zz equal the 3D Cauchy stress of the 3D energy at F_zz = 1 (autodiff)."""

    def w3(F3):
        J = jnp.linalg.det(F3)
        return 0.5 * MU * (jnp.sum(F3**2) - 3 - 2 * jnp.log(J)) + 0.5 * KAPPA * jnp.log(J) ** 2

    stress3 = jax.jit(lambda F3: jax.grad(w3)(F3) @ F3.T / jnp.linalg.det(F3))
    rng = np.random.default_rng(4)
    e_r = jnp.array([1.0, 0.0])
    one = jnp.asarray(1.0)
    for F in random_F(rng, 6):
        F3 = jnp.eye(3).at[:2, :2].set(F)
        s3 = stress3(F3)
        sigma, szz = cauchy_stress(jnp.asarray(F), one, one, e_r, MU, KAPPA)
        np.testing.assert_allclose(sigma, s3[:2, :2], rtol=1e-12, atol=1e-12)
        assert float(szz) == pytest.approx(float(s3[2, 2]), rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(s3[:2, 2], 0.0, atol=1e-14)


@pytest.mark.parametrize("lam", [0.7, 1.0, 1.3, 2.0])
def test_isochoric_uniaxial_closed_form(lam):
    """Fe = diag(λ, 1/λ): J = 1, σ = μ(Fe Feᵀ − I): σxx − σyy = μ(λ² − λ⁻²), σ_zz = 0."""
    one, e_r = jnp.asarray(1.0), jnp.array([1.0, 0.0])
    F = jnp.diag(jnp.array([lam, 1 / lam]))
    sigma, szz = cauchy_stress(F, one, one, e_r, MU, KAPPA)
    assert float(sigma[0, 0] - sigma[1, 1]) == pytest.approx(MU * (lam**2 - lam**-2), rel=1e-12, abs=1e-13)
    assert float(sigma[0, 0]) == pytest.approx(MU * (lam**2 - 1), rel=1e-12, abs=1e-13)
    assert float(sigma[1, 1]) == pytest.approx(MU * (lam**-2 - 1), rel=1e-12, abs=1e-13)
    assert abs(float(sigma[0, 1])) < 1e-14 and abs(float(szz)) < 1e-14
    W = 0.5 * MU * (lam**2 + lam**-2 - 2)
    assert float(neo_hookean(F, MU, KAPPA)) == pytest.approx(W, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("lam", [0.8, 1.0, 1.25])
def test_equibiaxial_closed_form(lam):
    """Fe = λI: J = λ², σxx = σyy = μ(1 − λ⁻²) + 2κ ln λ/λ², σ_zz = 2κ ln λ/λ²."""
    one, e_r = jnp.asarray(1.0), jnp.array([0.6, 0.8])
    sigma, szz = cauchy_stress(lam * jnp.eye(2), one, one, e_r, MU, KAPPA)
    s = MU * (1 - lam**-2) + 2 * KAPPA * np.log(lam) / lam**2
    np.testing.assert_allclose(sigma, s * np.eye(2), rtol=1e-12, atol=1e-13)
    assert float(szz) == pytest.approx(2 * KAPPA * np.log(lam) / lam**2, rel=1e-12, abs=1e-14)
    W = 0.5 * MU * (2 * lam**2 - 2 - 4 * np.log(lam)) + 0.5 * KAPPA * (2 * np.log(lam)) ** 2
    assert float(neo_hookean(lam * jnp.eye(2), MU, KAPPA)) == pytest.approx(W, rel=1e-12, abs=1e-15)


def test_growth_relieves_matching_stretch():
    """Grown by g, stretched by F = g·diag(λ, 1/λ): same stress as the ungrown Fe = diag(λ, 1/λ);
    energy per reference area scales by det G = g²."""
    g, lam = 1.4, 1.2
    e_r = jnp.array([0.0, 1.0])
    Fe = jnp.diag(jnp.array([lam, 1 / lam]))
    s0, _ = cauchy_stress(Fe, jnp.asarray(1.0), jnp.asarray(1.0), e_r, MU, KAPPA)
    s1, _ = cauchy_stress(g * Fe, jnp.asarray(g), jnp.asarray(g), e_r, MU, KAPPA)
    np.testing.assert_allclose(s1, s0, rtol=1e-12, atol=1e-14)
    psi = grown_energy_density(g * Fe, jnp.asarray(g), jnp.asarray(g), e_r, MU, KAPPA)
    assert float(psi) == pytest.approx(g**2 * float(neo_hookean(Fe, MU, KAPPA)), rel=1e-12)


def test_frame_invariance():
    rng = np.random.default_rng(5)
    for F in random_F(rng, 6):
        Q = rot(rng.uniform(0, 2 * np.pi))
        assert float(neo_hookean(jnp.asarray(Q @ F), MU, KAPPA)) == pytest.approx(
            float(neo_hookean(jnp.asarray(F), MU, KAPPA)), rel=1e-12)
        # grown energy: objectivity W(QF) = W(F), and rotating the reference frame with the
        # growth axes, ψ(Q F Qᵀ, Q e_r) = ψ(F, e_r), for anisotropic growth
        phi = rng.uniform(0, 2 * np.pi)
        e_r = np.array([np.cos(phi), np.sin(phi)])
        g_r, g_t = jnp.asarray(1.3), jnp.asarray(0.85)
        base = float(grown_energy_density(jnp.asarray(F), g_r, g_t, jnp.asarray(e_r), MU, KAPPA))
        left = float(grown_energy_density(jnp.asarray(Q @ F), g_r, g_t, jnp.asarray(e_r), MU, KAPPA))
        both = float(grown_energy_density(jnp.asarray(Q @ F @ Q.T), g_r, g_t, jnp.asarray(Q @ e_r), MU, KAPPA))
        assert left == pytest.approx(base, rel=1e-12)
        assert both == pytest.approx(base, rel=1e-12)
        # Cauchy stress is objective: σ(QF) = Q σ(F) Qᵀ
        s, _ = cauchy_stress(jnp.asarray(F), g_r, g_t, jnp.asarray(e_r), MU, KAPPA)
        sq, _ = cauchy_stress(jnp.asarray(Q @ F), g_r, g_t, jnp.asarray(e_r), MU, KAPPA)
        np.testing.assert_allclose(sq, Q @ np.asarray(s) @ Q.T, rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("F", [np.zeros((2, 2)), np.diag([1.0, -1.0]), np.array([[1.0, 2.0], [1.0, 2.0]]),
                               np.array([[0.0, 1.0], [1.0, 0.0]])])
def test_nonpositive_jacobian(F):
    F = jnp.asarray(F)
    assert float(neo_hookean(F, MU, KAPPA)) == np.inf
    one, e_r = jnp.asarray(1.0), jnp.array([1.0, 0.0])
    assert float(grown_energy_density(F, one, one, e_r, MU, KAPPA)) == np.inf
    sigma, szz = cauchy_stress(F, one, one, e_r, MU, KAPPA)
    assert np.all(np.isnan(sigma)) and np.isnan(szz)
    # NaN-safe: the gradient of the masked branch stays finite
    assert np.all(np.isfinite(jax.grad(neo_hookean)(F, MU, KAPPA)))


def test_batched_shapes_match_loop():
    rng = np.random.default_rng(6)
    F = random_F(rng, 5)
    phi = rng.uniform(0, 2 * np.pi, 5)
    e_r = np.stack([np.cos(phi), np.sin(phi)], -1)
    g_r, g_t = rng.uniform(0.9, 1.3, 5), rng.uniform(0.9, 1.3, 5)
    psi = grown_energy_density(jnp.asarray(F), jnp.asarray(g_r), jnp.asarray(g_t), jnp.asarray(e_r), MU, KAPPA)
    sig, szz = cauchy_stress(jnp.asarray(F), jnp.asarray(g_r), jnp.asarray(g_t), jnp.asarray(e_r), MU, KAPPA)
    assert psi.shape == (5,) and sig.shape == (5, 2, 2) and szz.shape == (5,)
    for k in range(5):
        args = (jnp.asarray(F[k]), jnp.asarray(g_r[k]), jnp.asarray(g_t[k]), jnp.asarray(e_r[k]), MU, KAPPA)
        assert float(psi[k]) == pytest.approx(float(grown_energy_density(*args)), rel=1e-14)
        np.testing.assert_allclose(sig[k], cauchy_stress(*args)[0], rtol=1e-13, atol=1e-15)


def test_von_mises():
    tau, p, s = 0.7, -2.3, 1.9
    z = jnp.asarray(0.0)
    # pure shear τ: √3 τ
    assert float(von_mises(jnp.array([[0.0, tau], [tau, 0.0]]), z)) == pytest.approx(np.sqrt(3) * tau, rel=1e-14)
    # hydrostatic: 0
    assert abs(float(von_mises(p * jnp.eye(2), jnp.asarray(p)))) < 1e-14
    # uniaxial: |s|
    assert float(von_mises(jnp.array([[s, 0.0], [0.0, 0.0]]), z)) == pytest.approx(s, rel=1e-14)
    assert float(von_mises(jnp.zeros((2, 2)), jnp.asarray(-s))) == pytest.approx(s, rel=1e-14)
    # invariance under adding a pressure and under rotation of the in-plane axes; compare with
    # √(3/2 s:s) of the 3D deviator
    rng = np.random.default_rng(7)
    a = rng.standard_normal((2, 2))
    sig = a + a.T
    szz = rng.standard_normal()
    full = np.zeros((3, 3))
    full[:2, :2], full[2, 2] = sig, szz
    dev = full - np.trace(full) / 3 * np.eye(3)
    ref = np.sqrt(1.5 * np.sum(dev * dev))
    Q = rot(0.9)
    assert float(von_mises(jnp.asarray(sig), jnp.asarray(szz))) == pytest.approx(ref, rel=1e-13)
    assert float(von_mises(jnp.asarray(Q @ sig @ Q.T + 5 * np.eye(2)), jnp.asarray(szz + 5))) == pytest.approx(
        ref, rel=1e-12)
