"""Linear wrinkling of the axisymmetric confined state: a 1D spectral eigenproblem per mode n.

Independent of the finite-element code: it uses the closed-form base state of
:mod:`jaxgrow.theory` (incompressible neo-Hookean, isotropic growth g) and the exact
incompressibility constraint, discretised in R only.

**Second variation.** Per unit reference volume the energy is
Ψ(F) = det G·μ/2 (|F G⁻¹|² − 2) − q (det F − det G), with the Lagrange multiplier
q = μ λr² − σrr (so that the Cauchy stress is σ = μ b_e − q I; λr = gR/r and σrr from
theory (M3), (M4)). For G = g I and a perturbation δu of the deformed position, both parts are
exactly quadratic in F (in 2D, det(F₀ + δF) = det F₀ + cof F₀ : δF + det δF), so

    δ²E = ∫∫ [ μ/2 |Grad δu|² − q det(Grad δu) ] R dR dΘ,

subject to the linearised constraint cof F₀ : Grad δu = 0. With F₀ = diag(r′, r/R) in the
polar frames and δu = U(R) cos nΘ e_r + V(R) sin nΘ e_θ,

    Grad δu = [[U′ cos, −(nU + V)/R sin], [V′ sin, (nV + U)/R cos]],

the constraint is (r/R) U′ + r′ (nV + U)/R = 0, i.e. V = −(β U′ + U)/n with β = r/r′ =
r²/(g²R), and the Θ-average gives per mode n ≥ 1

    Q_n[U] = π ∫_A^B { μ/2 [U′² + ((nV+U)/R)² + ((nU+V)/R)² + V′²]
                        − q [U′ (nV+U)/R + (nU+V) V′/R] } R dR.

plus a wall term. The outer surface is held on the wall bilaterally and slides without
friction, U(B) = 0; but the wall is curved, so a tangential displacement δu_θ at fixed
|x| = Rc needs the second-order radial displacement −δu_θ²/(2Rc), on which the contact
pressure p_c = −σrr(Rc) does work: the second-order energy gains
½ ∮ p_c δu_θ²/Rc ds = (π/2) p_c V(B)² (stabilising; the FE barrier's Hessian carries the same
term as its tangential stiffness force/|x|). The coefficient is checked by a rigid rotation
δu = r e_θ, which costs nothing on a frictionless circular wall: the interior part of its
second variation, −π Rc² p_c, and the wall part cancel (:func:`rotation_energy`).

The Euler–Lagrange equations of Q_n are the incremental equilibrium equations of the base
state for mode n (a fourth-order ODE in U); the natural boundary conditions are zero
incremental traction on R = A and, on R = B, an incremental shear traction balanced by the
wall term (not zero: the wall's normal turns as the surface slides).

**Layered tubes.** Each layer i has its μ_i, growth g_i and q_i = μ_i λr² − σrr on the
layered closed-form state (:func:`jaxgrow.theory.layered_state`); Q_n is the sum of the
layers' integrals. U and V are continuous across each interface; V = −(βU′ + U)/n with the
layer's β = r²/(g_i² R), so U′ jumps where the growth does. The incremental traction is
continuous as the natural condition.

**Bonded in an elastic confinement** (``confinement``: its ``mu`` = μ_c/μ and ``outer`` =
D): the tube and its confinement are one layered body A ≤ R ≤ D
(:func:`jaxgrow.theory.bonded_state`), the confinement its outermost layer (μ_c, no
growth), with U and V continuous across R = B like any interface; its outer surface R = D
is traction free, the natural condition: no clamp and no wall term. The body is free, so
mode n = 1 holds its rigid translation (ω = 0 at every g) and the scan starts at n = 2.

**Discretisation.** U = Σ_k c_k (1 − ξ) P_k(ξ) in the outermost layer (Legendre polynomials
on ξ ∈ [−1, 1] mapped to the layer; the factor imposes U(B) = 0) and U = Σ_k c_k P_k(ξ) in
the others, Gauss–Legendre quadrature; the interface conditions are imposed on the
coefficients through the null space of their constraint rows; Q_n = cᵀ K c and the mass
M = ∫ (U² + V²) R dR. The state is stable for mode n when the smallest eigenvalue ω_n of
K c = ω M c is positive; g_w(n) is the first g at which it vanishes (bisection), and the
wrinkling onset is g_w = min_n g_w(n).

Check: for a thick tube and large n the onset approaches Biot's surface instability of a
compressed neo-Hookean half-space, λr/λθ = 3.383 at the free surface (tests).
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.polynomial import legendre as L

from . import theory

__all__ = ["mode_stiffness", "mode_matrices", "lowest_eigenvalue", "critical_g_mode",
           "wrinkling_onset", "rotation_energy", "g_range"]

BIOT_STRETCH_RATIO = 3.3830  # plane-strain neo-Hookean half-space (Biot 1963)


@functools.lru_cache(maxsize=64)
def _basis(K, lo, hi, n_quad, clamp_outer):
    """Quadrature (R, weights) on [lo, hi] and values and R-derivatives (0..2) of the basis
    φ_k = (1 − ξ)P_k(ξ) (``clamp_outer``: φ_k(hi) = 0) or φ_k = P_k(ξ)."""
    xi, w = L.leggauss(n_quad)
    R = 0.5 * (hi - lo) * (xi + 1.0) + lo
    J = 2.0 / (hi - lo)  # dξ/dR
    vals = np.zeros((3, n_quad, K))
    ends = np.zeros((2, 2, K))  # (ξ = −1, +1) × (value, d/dR)
    for k in range(K):
        c = np.zeros(k + 1)
        c[k] = 1.0
        p, dp, d2p = (L.legval(xi, L.legder(c, m)) for m in range(3))
        pe, dpe = (L.legval(np.array([-1.0, 1.0]), L.legder(c, m)) for m in range(2))
        if clamp_outer:
            vals[:, :, k] = [(1 - xi) * p, J * ((1 - xi) * dp - p), J**2 * ((1 - xi) * d2p - 2 * dp)]
            ends[:, 0, k] = (1 - np.array([-1.0, 1.0])) * pe
            ends[:, 1, k] = J * ((1 - np.array([-1.0, 1.0])) * dpe - pe)
        else:
            vals[:, :, k] = [p, J * dp, J**2 * d2p]
            ends[:, 0, k], ends[:, 1, k] = pe, J * dpe
    return R, 0.5 * (hi - lo) * w, vals, ends


def mode_stiffness(g: float, n: int, ab: float, gap: float = 0.0, K: int = 40,
                   n_quad: int | None = None, mu: float = 1.0, layers=None, confinement=None):
    """(K_n, M_n): stiffness and mass matrices of mode n at growth g (module doc),
    K_n = interior + wall term (:func:`mode_matrices`)."""
    Ki, Kw, M = mode_matrices(g, n, ab, gap, K, n_quad, mu, layers, confinement)
    return Ki + Kw, M


def _layer_blocks(state, i, n, K, n_quad, mu, clamp_outer):
    """Interior stiffness and mass (K×K) of layer i, and its basis at both ends."""
    lo, hi = state.bounds[i], state.bounds[i + 1]
    gi, mui = state.growth[i], mu * state.mu[i]
    R, w, (U, dU, d2U), ends = _basis(int(K), float(lo), float(hi), int(n_quad),
                                      bool(clamp_outer))
    r = state.radius(np.clip(R, lo, hi))
    lam_r = gi * R / r
    q = mui * lam_r**2 - mu * state.sigma_rr(R)
    beta = r**2 / (gi**2 * R)
    dbeta = 2.0 - r**2 / (gi**2 * R**2)
    V = -(beta[:, None] * dU + U) / n
    dV = -(dbeta[:, None] * dU + beta[:, None] * d2U + dU) / n
    a = (n * V + U) / R[:, None]  # δF22 / cos
    b = (n * U + V) / R[:, None]  # −δF12 / sin
    wq = np.pi * w * R

    def gram(X, Y, weight):
        return (X * weight[:, None]).T @ Y

    # μ/2 |Grad δu|² − q det(Grad δu), averaged over Θ; det = U′·a + b·V′ (times ½ each)
    Kmat = (0.5 * mui * (gram(dU, dU, wq) + gram(a, a, wq) + gram(b, b, wq) + gram(dV, dV, wq))
            - 0.5 * (gram(dU, a, q * wq) + gram(a, dU, q * wq))
            - 0.5 * (gram(b, dV, q * wq) + gram(dV, b, q * wq)))
    Mmat = gram(U, U, wq) + gram(V, V, wq)
    # U and V at R = lo, hi: V = −(β U′ + U)/n with this layer's β
    beta_e = state.r_bounds[i:i + 2] ** 2 / (gi**2 * np.array([lo, hi]))
    u_end = ends[:, 0, :]
    v_end = -(beta_e[:, None] * ends[:, 1, :] + u_end) / n
    return Kmat, Mmat, u_end, v_end


def mode_matrices(g: float, n: int, ab: float, gap: float = 0.0, K: int = 40,
                  n_quad: int | None = None, mu: float = 1.0, layers=None, confinement=None):
    """(K_interior, K_wall, M): the volume integral of Q_n, the wall's curvature term and the
    mass matrix, in the coordinates of the basis that satisfies the interface conditions
    (K×K for one layer; K per layer less two per interface for a layered tube).

    ``layers`` (:class:`jaxgrow.layers.Layers`): each layer has its own basis (the outermost
    one vanishing at R = B), its own μ_i, growth g_i and q_i = μ_i λr² − σrr; U and V are
    continuous across each interface (V = −(βU′ + U)/n jumps with β = r²/(g_i² R) where the
    growth jumps, so U′ does), which the null space of the interface constraints imposes; the
    traction is continuous as the natural condition. ``confinement``: bonded in an elastic
    confinement (module doc; no gap), the outer surface R = D free, no wall term."""
    if n < 1:
        raise ValueError(f"mode number n must be >= 1; got {n}")
    n_quad = 3 * K if n_quad is None else n_quad
    state = _base_state(g, ab, gap, layers, confinement)
    nl = len(state.mu)
    clamp = confinement is None
    blocks = [_layer_blocks(state, i, n, K, n_quad, mu, clamp and i == nl - 1)
              for i in range(nl)]
    Kmat = np.zeros((nl * K, nl * K))
    Mmat = np.zeros_like(Kmat)
    for i, (Ki, Mi, _, _) in enumerate(blocks):
        Kmat[i * K:(i + 1) * K, i * K:(i + 1) * K] = Ki
        Mmat[i * K:(i + 1) * K, i * K:(i + 1) * K] = Mi
    # wall term: the second-order energy of the contact pressure p_c = −σrr(Rc) on the radial
    # displacement −δu_θ²/(2Rc) that keeps a sliding node on the wall (module doc):
    # ½ ∮ p_c δu_θ²/Rc ds = (π/2) p_c V(B)²
    p_c = 0.0 if confinement is not None else mu * state.pressure
    vb = np.zeros(nl * K)
    vb[(nl - 1) * K:] = blocks[-1][3][1]
    Kwall = 0.5 * np.pi * p_c * np.outer(vb, vb)
    if nl > 1:
        rows = []
        for i in range(nl - 1):
            for which in (2, 3):  # U, V continuous at the interface
                row = np.zeros(nl * K)
                row[i * K:(i + 1) * K] = blocks[i][which][1]
                row[(i + 1) * K:(i + 2) * K] = -blocks[i + 1][which][0]
                rows.append(row / np.linalg.norm(row))
        _, sv, vt = np.linalg.svd(np.asarray(rows))
        Z = vt[len(rows):].T
        Kmat, Kwall, Mmat = (Z.T @ X @ Z for X in (Kmat, Kwall, Mmat))
    return 0.5 * (Kmat + Kmat.T), Kwall, 0.5 * (Mmat + Mmat.T)


def _base_state(g, ab, gap, layers, confinement):
    """The closed-form axisymmetric state the modes perturb: in the rigid wall, or bonded in
    ``confinement`` (one body to R = D)."""
    if confinement is None:
        return theory.layered_state(g, ab, layers, gap)
    if gap:
        raise ValueError("a bonded confinement has no gap to its tube")
    return theory.bonded_state(g, ab, layers, confinement.mu, confinement.outer)


def rotation_energy(g: float, ab: float, gap: float = 0.0, layers=None, n_quad: int = 200,
                    mu: float = 1.0) -> tuple[float, float]:
    """(interior, wall) second-order energies of a rigid rotation δu = r e_θ (n = 0, U = 0,
    V = r(R)): 2π ∫ {μ_i/2 [V′² + (V/R)²] − q V V′/R} R dR and π p_c V(B)² (the wall term of
    :func:`mode_matrices` for n = 0). A rigid rotation costs nothing on a frictionless
    circular wall, so the two must cancel; this checks the wall term's coefficient."""
    state = theory.layered_state(g, ab, layers, gap)
    xi, w = L.leggauss(n_quad)
    total = 0.0
    for i in range(len(state.mu)):
        lo, hi = state.bounds[i], state.bounds[i + 1]
        R = 0.5 * (hi - lo) * (xi + 1.0) + lo
        gi, mui = state.growth[i], mu * state.mu[i]
        r = state.radius(R)
        q = mui * (gi * R / r) ** 2 - mu * state.sigma_rr(R)
        V, dV = r, gi**2 * R / r  # r r′ = g_i² R
        dens = 0.5 * mui * (dV**2 + (V / R) ** 2) - q * V * dV / R
        total += 2.0 * np.pi * float(np.sum(0.5 * (hi - lo) * w * dens * R))
    wall = np.pi * mu * state.pressure * state.b**2
    return total, float(wall)


def lowest_eigenvalue(g, n, ab, gap=0.0, K=40, layers=None, confinement=None) -> float:
    """Smallest ω of K_n c = ω M_n c (negative: the base state is unstable in mode n)."""
    Kn, Mn = mode_stiffness(g, n, ab, gap, K, layers=layers, confinement=confinement)
    Lc = np.linalg.cholesky(Mn)
    Li = np.linalg.inv(Lc)
    return float(np.linalg.eigvalsh(Li @ Kn @ Li.T)[0])


def critical_g_mode(n, ab, gap=0.0, K=40, tol=1e-10, layers=None, confinement=None):
    """First g in (contact, closure) at which mode n loses stability, or None."""
    g_lo, g_hi = g_range(ab, gap, layers, confinement)
    ev = lambda gg: lowest_eigenvalue(gg, n, ab, gap, K, layers, confinement)  # noqa: E731
    if ev(g_lo) <= 0:
        return g_lo
    # scan for the first sign change, then bisect
    grid = np.linspace(g_lo, g_hi, 21)
    prev = g_lo
    for gg in grid[1:]:
        if ev(gg) <= 0:
            lo, hi = prev, gg
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if ev(mid) > 0:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        prev = gg
    return None


def g_range(ab, gap, layers, confinement=None):
    """(g just after contact, g just before closure) of the axisymmetric confined state;
    bonded in ``confinement``: from g = 1 to the lumen's closure there (up to g = 4)."""
    if confinement is not None:
        close = theory.compliant_g_close(ab, layers, gap, confinement.mu, confinement.outer)
        return 1.0 + 1e-9, (4.0 if close is None else close) * (1 - 1e-6)
    if layers is None or layers.uniform_growth:
        return (float(theory.g_contact(ab, gap)) * (1 + 1e-9),
                float(theory.g_close(ab, gap)) * (1 - 1e-6))
    crit = theory.layered_critical_g(ab, layers, gap)
    return crit["g_contact"] * (1 + 1e-9), crit["g_close"] * (1 - 1e-6)


def wrinkling_onset(ab, gap=0.0, n_max=80, K=40, layers=None, confinement=None):
    """(g_w, n_w, table): the smallest critical g over n = 1..n_max (2..n_max bonded in a
    ``confinement``: n = 1 is then the free body's translation) and its mode; ``table`` maps
    n to g_w(n) (None where the mode stays stable up to closure)."""
    first = 1 if confinement is None else 2
    table = {n: critical_g_mode(n, ab, gap, K, layers=layers, confinement=confinement)
             for n in range(first, n_max + 1)}
    finite = {n: g for n, g in table.items() if g is not None}
    if not finite:
        return None, None, table
    n_w = min(finite, key=finite.get)
    return finite[n_w], n_w, table
