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
|x| = Rc needs the second-order radial displacement −δu_θ²/Rc, on which the contact pressure
p_c = −σrr(Rc) does work: δ²E gains ∮ p_c δu_θ²/Rc ds = π p_c V(B)² (stabilising; the FE
barrier's Hessian carries the same term as its tangential stiffness force/|x|).

The Euler–Lagrange equations of Q_n are the incremental equilibrium equations of the base
state for mode n (a fourth-order ODE in U); the natural boundary conditions are zero
incremental traction on R = A and, on R = B, zero incremental shear traction including the
wall term.

**Discretisation.** U = Σ_k c_k (1 − ξ) P_k(ξ) (Legendre polynomials on ξ ∈ [−1, 1] mapped to
[A, B]; the factor imposes U(B) = 0), Gauss–Legendre quadrature; Q_n = cᵀ K c and the mass
M = ∫ (U² + V²) R dR. The state is stable for mode n when the smallest eigenvalue ω_n of
K c = ω M c is positive; g_w(n) is the first g at which it vanishes (bisection), and the
wrinkling onset is g_w = min_n g_w(n).

Check: for a thick tube and large n the onset approaches Biot's surface instability of a
compressed neo-Hookean half-space, λr/λθ = 3.383 at the free surface (tests).
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import legendre as L

from . import theory

__all__ = ["mode_stiffness", "lowest_eigenvalue", "critical_g_mode", "wrinkling_onset"]

BIOT_STRETCH_RATIO = 3.3830  # plane-strain neo-Hookean half-space (Biot 1963)


def _basis(K, ab, n_quad):
    """Values and R-derivatives (0..2) of φ_k = (1 − ξ)P_k(ξ) at the quadrature points."""
    xi, w = L.leggauss(n_quad)
    A, B = ab, 1.0
    R = 0.5 * (B - A) * (xi + 1.0) + A
    J = 2.0 / (B - A)  # dξ/dR
    vals = np.zeros((3, n_quad, K))
    for k in range(K):
        c = np.zeros(k + 1)
        c[k] = 1.0
        p = L.legval(xi, c)
        dp = L.legval(xi, L.legder(c))
        d2p = L.legval(xi, L.legder(c, 2))
        vals[0, :, k] = (1 - xi) * p
        vals[1, :, k] = J * ((1 - xi) * dp - p)
        vals[2, :, k] = J**2 * ((1 - xi) * d2p - 2 * dp)
    return R, 0.5 * (B - A) * w, vals


def mode_stiffness(g: float, n: int, ab: float, gap: float = 0.0, K: int = 40,
                   n_quad: int | None = None, mu: float = 1.0):
    """(K_n, M_n): stiffness and mass matrices (K×K) of mode n at growth g (module doc),
    K_n = interior + wall term (:func:`mode_matrices`)."""
    Ki, Kw, M = mode_matrices(g, n, ab, gap, K, n_quad, mu)
    return Ki + Kw, M


def mode_matrices(g: float, n: int, ab: float, gap: float = 0.0, K: int = 40,
                  n_quad: int | None = None, mu: float = 1.0):
    """(K_interior, K_wall, M): the volume integral of Q_n, the wall's curvature term and the
    mass matrix (K×K each)."""
    if n < 1:
        raise ValueError(f"mode number n must be >= 1; got {n}")
    n_quad = 3 * K if n_quad is None else n_quad
    R, w, (phi, dphi, d2phi) = _basis(K, ab, n_quad)
    r = theory.deformed_radius(R, g, ab, gap)
    lam_r = g * R / r
    q = mu * lam_r**2 - mu * theory.sigma_rr(r, g, ab, gap)
    beta = r**2 / (g**2 * R)
    dbeta = 2.0 - r**2 / (g**2 * R**2)
    U, dU, d2U = phi, dphi, d2phi
    V = -(beta[:, None] * dU + U) / n
    dV = -(dbeta[:, None] * dU + beta[:, None] * d2U + dU) / n
    a = (n * V + U) / R[:, None]  # δF22 / cos
    b = (n * U + V) / R[:, None]  # −δF12 / sin
    wq = np.pi * w * R

    def gram(X, Y, weight):
        return (X * weight[:, None]).T @ Y

    # μ/2 |Grad δu|² − q det(Grad δu), averaged over Θ; det = U′·a + b·V′ (times ½ each)
    Kmat = (0.5 * mu * (gram(dU, dU, wq) + gram(a, a, wq) + gram(b, b, wq) + gram(dV, dV, wq))
            - 0.5 * (gram(dU, a, q * wq) + gram(a, dU, q * wq))
            - 0.5 * (gram(b, dV, q * wq) + gram(dV, b, q * wq)))
    Mmat = gram(U, U, wq) + gram(V, V, wq)
    # wall term π p_c V(B)², p_c = −σrr on the wall (see module doc): U(B) = 0, so
    # V(B) = −β(B) U′(B)/n with U′(B) = Σ c_k φ_k′(B), φ_k′(B) = −(2/(B − A)) P_k(1)
    rc = float(theory.confinement_radius(ab, gap))
    p_c = -mu * float(theory.sigma_rr(rc, g, ab, gap))
    beta_b = rc**2 / g**2
    vb = -beta_b * (-2.0 / (1.0 - ab)) * np.ones(K) / n
    Kwall = np.pi * p_c * np.outer(vb, vb)
    return 0.5 * (Kmat + Kmat.T), Kwall, 0.5 * (Mmat + Mmat.T)


def lowest_eigenvalue(g, n, ab, gap=0.0, K=40) -> float:
    """Smallest ω of K_n c = ω M_n c (negative: the base state is unstable in mode n)."""
    Kn, Mn = mode_stiffness(g, n, ab, gap, K)
    Lc = np.linalg.cholesky(Mn)
    Li = np.linalg.inv(Lc)
    return float(np.linalg.eigvalsh(Li @ Kn @ Li.T)[0])


def critical_g_mode(n, ab, gap=0.0, K=40, tol=1e-10):
    """First g in (contact, closure) at which mode n loses stability, or None."""
    g_lo = float(theory.g_contact(ab, gap)) * (1 + 1e-9)
    g_hi = float(theory.g_close(ab, gap)) * (1 - 1e-6)
    if lowest_eigenvalue(g_lo, n, ab, gap, K) <= 0:
        return g_lo
    # scan for the first sign change, then bisect
    grid = np.linspace(g_lo, g_hi, 21)
    prev = g_lo
    for gg in grid[1:]:
        if lowest_eigenvalue(gg, n, ab, gap, K) <= 0:
            lo, hi = prev, gg
            while hi - lo > tol:
                mid = 0.5 * (lo + hi)
                if lowest_eigenvalue(mid, n, ab, gap, K) > 0:
                    lo = mid
                else:
                    hi = mid
            return 0.5 * (lo + hi)
        prev = gg
    return None


def wrinkling_onset(ab, gap=0.0, n_max=80, K=40):
    """(g_w, n_w, table): the smallest critical g over n = 1..n_max and its mode; ``table``
    maps n to g_w(n) (None where the mode stays stable up to closure)."""
    table = {n: critical_g_mode(n, ab, gap, K) for n in range(1, n_max + 1)}
    finite = {n: g for n, g in table.items() if g is not None}
    if not finite:
        return None, None, table
    n_w = min(finite, key=finite.get)
    return finite[n_w], n_w, table
