"""The 1D wrinkling eigenproblem (jaxgrow.wrinkling) against a 2D brute-force second variation,
Biot's half-space limit, spectral convergence, and the finite elements (slow)."""

import json
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow import theory, wrinkling


def brute_force_second_variation(c, g, n, ab, K, nR=200, nT=None):
    """∫∫ [μ/2 |∇δx|² − q det ∇δx] dA on a tensor grid, with ∇δx the Cartesian gradient of the
    field δx(X) = U cos nΘ e_r + V sin nΘ e_θ obtained by autodiff, and V from the
    constraint written as tr(F₀⁻¹ ∇δx) = 0 with F₀ = ∂x₀/∂X of x₀ = r(R) X/R (autodiff too).
    Returns (Q, max |tr(F₀⁻¹∇δx)|)."""
    nT = nT or 8 * n + 8
    xi, w = np.polynomial.legendre.leggauss(nR)
    R = 0.5 * (1 - ab) * (xi + 1) + ab
    wR = 0.5 * (1 - ab) * w
    T = 2 * np.pi * np.arange(nT) / nT
    wT = 2 * np.pi / nT

    def U_of(Rs):  # the basis (1 − ξ)P_k(ξ) with coefficients c, as a jnp function of R
        x = 2 * (Rs - ab) / (1 - ab) - 1
        p_prev, p = jnp.ones_like(x), x
        out = c[0] * (1 - x) * p_prev
        if len(c) > 1:
            out = out + c[1] * (1 - x) * p
        for k in range(2, len(c)):
            p_prev, p = p, ((2 * k - 1) * x * p - (k - 1) * p_prev) / k
            out = out + c[k] * (1 - x) * p
        return out

    def r_of(Rs):
        return jnp.sqrt(1.0 + g**2 * (Rs**2 - 1.0))

    def V_of(Rs):
        beta = r_of(Rs) ** 2 / (g**2 * Rs)
        return -(beta * jax.grad(U_of)(Rs) + U_of(Rs)) / n

    def dx(X):
        Rs = jnp.linalg.norm(X)
        th = jnp.arctan2(X[1], X[0])
        er = jnp.array([jnp.cos(th), jnp.sin(th)])
        et = jnp.array([-jnp.sin(th), jnp.cos(th)])
        return U_of(Rs) * jnp.cos(n * th) * er + V_of(Rs) * jnp.sin(n * th) * et

    def x0(X):
        Rs = jnp.linalg.norm(X)
        return r_of(Rs) * X / Rs

    grad_dx = jax.jit(jax.vmap(jax.jacfwd(dx)))
    grad_x0 = jax.jit(jax.vmap(jax.jacfwd(x0)))
    RR, TT = np.meshgrid(R, T, indexing="ij")
    X = np.stack([RR * np.cos(TT), RR * np.sin(TT)], -1).reshape(-1, 2)
    D = np.asarray(grad_dx(jnp.asarray(X)))
    F0 = np.asarray(grad_x0(jnp.asarray(X)))
    r = np.asarray(r_of(RR.ravel()))
    q = (g * RR.ravel() / r) ** 2 - theory.sigma_rr(r, g, ab)
    dens = 0.5 * np.sum(D**2, axis=(1, 2)) - q * np.linalg.det(D)
    weights = (wR[:, None] * RR * wT).ravel()
    constraint = np.einsum("kij,kji->k", np.linalg.inv(F0), D)
    return float(np.sum(dens * weights)), float(np.max(np.abs(constraint)))


@pytest.mark.parametrize("n", [3, 8])
def test_quadratic_form_equals_brute_force_2d_integral(n):
    ab, g, K = 0.6, 1.12, 8
    c = np.random.default_rng(n).standard_normal(K) * 0.1
    Kn, _, _ = wrinkling.mode_matrices(g, n, ab, K=K)
    q_brute, con = brute_force_second_variation(jnp.asarray(c), g, n, ab, K)
    assert con < 1e-10  # the eliminated V satisfies the linearised incompressibility
    assert float(c @ Kn @ c) == pytest.approx(q_brute, rel=1e-9)


def test_wall_term_is_pressure_work_on_second_order_radial_displacement():
    """(π/2) p_c V(B)² with p_c = −σrr(Rc): V(B) from the basis (brute force: V_of at R = B).
    The coefficient is the one that makes a rigid rotation free (test_rigid_rotation_...)."""
    ab, g, n, K = 0.7, 1.2, 5, 6
    c = np.random.default_rng(1).standard_normal(K)
    _, Kw, _ = wrinkling.mode_matrices(g, n, ab, K=K)
    xi = 1.0  # R = B
    P = [np.polynomial.legendre.legval(xi, np.eye(K)[k]) for k in range(K)]
    dU = sum(ck * (-2.0 / (1 - ab)) * pk for ck, pk in zip(c, P))  # d/dR of (1 − ξ)P_k at ξ = 1
    V_B = -(1.0 / g**2) * dU / n  # β(B) = Rc²/(g²B) = 1/g² without a gap
    p_c = -theory.sigma_rr(1.0, g, ab)
    assert float(c @ Kw @ c) == pytest.approx(0.5 * np.pi * p_c * V_B**2, rel=1e-12)
    assert p_c > 0


def test_spectral_convergence_in_K():
    g30 = wrinkling.critical_g_mode(8, 0.6, K=30, tol=1e-12)
    g60 = wrinkling.critical_g_mode(8, 0.6, K=60, tol=1e-12)
    assert abs(g30 - g60) < 1e-9


def test_short_waves_approach_biot_half_space():
    """For n → ∞ the mode lives in a boundary layer where the strain is uniform: the onset
    stretch ratio at the inner surface tends to Biot's 3.383 from below (longer waves
    feel the curvature and the confinement and go first)."""
    ratios = [theory.stretch_ratio_inner(wrinkling.critical_g_mode(n, 0.6, K=80, tol=1e-9), 0.6)
              for n in (40, 100, 200)]
    assert ratios[0] < ratios[1] < ratios[2] < wrinkling.BIOT_STRETCH_RATIO
    assert ratios[2] == pytest.approx(wrinkling.BIOT_STRETCH_RATIO, rel=1e-2)


def test_stable_just_after_contact():
    for n in (1, 2, 5, 20):
        assert wrinkling.lowest_eigenvalue(1.001, n, 0.6) > 0


def test_cli_ode_only_json():
    out = subprocess.run([sys.executable, "-m", "jaxgrow", "stability", "--ab", "0.6",
                          "--ode-only", "--n-max", "6", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    assert set(d) >= {"g_w", "mode", "g_w_ode", "mode_ode"}
    g_ref, n_ref, _ = wrinkling.wrinkling_onset(0.6, n_max=6)
    assert d["g_w_ode"] == pytest.approx(g_ref, rel=1e-12) and d["mode_ode"] == n_ref
    bad = subprocess.run([sys.executable, "-m", "jaxgrow", "stability", "--ab", "1.2", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "--ab" in bad.stderr


@pytest.mark.slow
def test_fe_wrinkling_matches_ode_at_ab_06():
    """Default mesh (128 × 16), κ/μ = 3e4: the FE onset within 1% of the ODE; the mode within
    the ODE's flat minimum (modes whose onset is within 0.1% of the minimum)."""
    from jaxgrow.stability import stability_report

    r = stability_report(0.6, n_max=30, K=30)
    assert abs(r["relative_difference"]) < 1e-2
    assert r["mode"] in r["ode_modes_within_0.1_percent"] or abs(r["mode"] - r["mode_ode"]) <= 2


@pytest.mark.parametrize("layers_args, gap", [(None, 0.0), (None, 0.4), ((0.2, 10.0, "both"), 0.0),
                                              ((0.1, 30.0, "inner"), 0.0)])
def test_rigid_rotation_is_a_zero_mode(layers_args, gap):
    """On a frictionless circular wall a rigid rotation δu = r e_θ costs nothing: the interior
    second variation (negative: the compressive prestress) and the wall term cancel. With the
    wall term of a "zero shear traction" condition (none) or twice ours they would not."""
    from jaxgrow.layers import Layers

    layers = None if layers_args is None else Layers.inner_layer(0.7, *layers_args)
    g = 1.2 if gap == 0 else 1.3
    interior, wall = wrinkling.rotation_energy(g, 0.7, gap, layers)
    assert wall > 0.1
    assert abs(interior + wall) < 1e-10 * wall


def test_layered_with_equal_moduli_is_the_single_layer_onset():
    """M = 1, both layers growing: the piecewise basis with interface constraints gives the
    single-layer onset (an independent discretisation of the same problem)."""
    from jaxgrow.layers import Layers

    g1 = wrinkling.critical_g_mode(8, 0.6, tol=1e-13)
    for T in (0.1, 0.5):
        gl = wrinkling.critical_g_mode(8, 0.6, tol=1e-13, layers=Layers.inner_layer(0.6, T, 1.0))
        assert abs(gl - g1) < 1e-9


def test_stiff_thin_layer_wrinkles_early_at_the_film_wavelength():
    """A thin stiff layer on a soft substrate (M = 30, T = 0.1, A/B = 0.7): the onset drops far
    below the single-layer one, at a wavelength near the film-on-substrate value
    2π t (M/3)^(1/3) (t the film thickness): n ≈ 2πA/λ."""
    from jaxgrow.layers import Layers

    layers = Layers.inner_layer(0.7, 0.1, 30.0)
    g, n, _ = wrinkling.wrinkling_onset(0.7, n_max=30, layers=layers)
    g1, _, _ = wrinkling.wrinkling_onset(0.7, n_max=30)
    t = 0.1 * 0.3
    n_film = 2 * np.pi * 0.7 / (2 * np.pi * t * (30.0 / 3.0) ** (1 / 3))
    assert g < 1.05 < g1
    assert abs(n - n_film) / n_film < 0.25


def test_bonded_state_is_one_body_with_a_free_outer_surface():
    """theory.bonded_state: the tube and its bonded confinement as one layered body to R = D.
    Its σrr vanishes on the outer surface, and its tube part is layered_state's in the same
    elastic confinement (outer and inner radius), one material or layered."""
    from jaxgrow.layers import Layers

    for layers in (None, Layers.inner_layer(0.6, 0.2, 10.0)):
        for g in (1.1, 1.3):
            body = theory.bonded_state(g, 0.6, layers, 10.0, 4.0)
            tube = theory.layered_state(g, 0.6, layers, 0.0, 10.0, 4.0)
            assert abs(body.sigma_rr(4.0)) < 1e-11
            assert body.radius(1.0) == pytest.approx(tube.b, rel=1e-12)
            assert body.a == pytest.approx(tube.a, rel=1e-12)
            assert body.sigma_rr(1.0) == pytest.approx(-tube.pressure, rel=1e-10)


def test_a_bonded_free_body_translates_at_no_cost():
    """Bonded in its confinement the body is free: mode n = 1 holds its rigid translation,
    ω = 0 at every g (to round-off against the n = 2 stiffness), which is why the scan starts
    at n = 2; in the rigid wall the same mode is stiff."""
    from jaxgrow.confinement import Confinement

    c = Confinement(10.0, 4.0)
    for g in (1.05, 1.2):
        w1 = wrinkling.lowest_eigenvalue(g, 1, 0.6, confinement=c)
        w2 = wrinkling.lowest_eigenvalue(g, 2, 0.6, confinement=c)
        assert w2 > 0.1 and abs(w1) < 1e-7 * w2
    assert wrinkling.lowest_eigenvalue(1.1, 1, 0.6) > 1.0
    _, _, table = wrinkling.wrinkling_onset(0.6, n_max=4, confinement=c)
    assert sorted(table) == [2, 3, 4]


def test_a_stiff_bonded_confinement_is_a_clamped_wall():
    """μ_c/μ = 10⁶: the bonded confinement holds the outer surface fixed (no sliding), so
    mode 8's onset is that of the rigid wall's formulation with V(B) = 0 imposed by a penalty
    on its wall term (a second calculation), and lies above the frictionless wall's; a softer
    confinement wrinkles later."""
    from jaxgrow.confinement import Confinement

    def clamped(g):
        Ki, Kw, M = wrinkling.mode_matrices(g, 8, 0.6)
        Kc = Ki + 1e9 * Kw / (0.5 * np.pi * theory.layered_state(g, 0.6).pressure)
        Li = np.linalg.inv(np.linalg.cholesky(M))
        return np.linalg.eigvalsh(Li @ Kc @ Li.T)[0]

    lo, hi = 1.1, 1.2  # clamped(lo) > 0 > clamped(hi)
    for _ in range(50):
        lo, hi = (lo, 0.5 * (lo + hi)) if clamped(0.5 * (lo + hi)) < 0 else (0.5 * (lo + hi), hi)
    g_clamped = 0.5 * (lo + hi)
    stiff = wrinkling.critical_g_mode(8, 0.6, confinement=Confinement(1e6, 4.0))
    assert stiff == pytest.approx(g_clamped, rel=5e-6)
    assert stiff > wrinkling.critical_g_mode(8, 0.6) * (1 + 1e-4)
    soft = [wrinkling.critical_g_mode(8, 0.6, confinement=Confinement(m, 4.0))
            for m in (1e4, 100.0, 10.0)]
    assert stiff < soft[0] < soft[1] < soft[2]


def test_cli_ode_only_bonded_json_and_refusals():
    """``stability --confinement bonded``: the JSON is wrinkling_onset's with the
    confinement; a gap, a missing modulus, or the sliding confinement are refused (exit 2)."""
    from jaxgrow.confinement import Confinement

    base = [sys.executable, "-m", "jaxgrow", "stability", "--ab", "0.6", "--ode-only",
            "--n-max", "6", "--json"]
    bonded = ["--confinement", "bonded", "--mu-confinement", "10", "--confinement-outer", "4"]
    out = subprocess.run(base + bonded, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    d = json.loads(out.stdout)
    g_ref, n_ref, _ = wrinkling.wrinkling_onset(0.6, n_max=6, confinement=Confinement(10.0, 4.0))
    assert d["g_w_ode"] == pytest.approx(g_ref, rel=1e-12) and d["mode_ode"] == n_ref
    assert d["confinement"] == {"kind": "bonded", "mu_relative": 10.0, "outer": 4.0}
    for extra, needle in ((bonded + ["--gap", "0.1"], "no gap"),
                          (["--confinement", "bonded"], "needs --mu-confinement"),
                          (["--confinement", "elastic"], "invalid choice")):
        bad = subprocess.run(base + extra, capture_output=True, text=True, timeout=120)
        assert bad.returncode == 2 and needle in bad.stderr, bad.stderr


@pytest.mark.slow
def test_fe_wrinkling_bonded_in_a_soft_confinement_matches_the_ode():
    """A/B = 0.6 bonded in μ_c/μ = 10, D = 4, on 128×16 with the quad volumetric term (the
    confinement deforms with the mode, and per-triangle incompressibility locks it): the FE
    onset within 1 % of the 1D calculation, its mode within two of the 1D mode."""
    from jaxgrow.confinement import Confinement
    from jaxgrow.stability import stability_report

    r = stability_report(0.6, n_max=20, K=30, confinement=Confinement(10.0, 4.0),
                         volumetric="quad")
    assert abs(r["relative_difference"]) < 1e-2
    assert abs(r["mode"] - r["mode_ode"]) <= 2
    assert r["confinement"]["mu_relative"] == 10.0
