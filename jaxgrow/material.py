"""Pure energy densities and growth kinematics (plane strain, in-plane 2×2 tensors).

Growth follows the multiplicative split F = Fe·G (paper Eq. 1). The stored energy per unit
reference area is det(G)·W(Fe) with Fe = F·G⁻¹ (MODEL.md). In plane strain G_zz = 1 and
λz = 1, so only the in-plane 2×2 blocks appear; the out-of-plane stretch enters I1 as +1.

Material (MODEL.md, nearly incompressible neo-Hookean):

    W(Fe) = μ/2 (I1 − 3 − 2 ln J) + κ/2 (ln J)²,   I1 = |Fe|² + 1,  J = det Fe,

which tends to the paper's incompressible W = μ/2(λr² + λθ² + λz² − 3) (its Eq. 4 with the
"+3" typo corrected) as κ/μ → ∞.
"""

from __future__ import annotations

import jax.numpy as jnp

__all__ = [
    "neo_hookean",
    "growth_tensor",
    "grown_energy_density",
    "neo_hookean_near_identity",
    "grown_energy_density_near_identity",
    "cauchy_stress",
    "von_mises",
]


def _det2(F):
    return F[..., 0, 0] * F[..., 1, 1] - F[..., 0, 1] * F[..., 1, 0]


def neo_hookean(Fe, mu, kappa):
    """Energy per unit (intermediate) area W(Fe), Fe (..., 2, 2) in-plane; +inf if J ≤ 0."""
    J = _det2(Fe)
    ok = J > 0
    logJ = jnp.log(jnp.where(ok, J, 1.0))  # NaN-safe: masked branch has a finite gradient
    I1 = jnp.sum(Fe**2, axis=(-2, -1)) + 1.0
    W = 0.5 * mu * (I1 - 3.0 - 2.0 * logJ) + 0.5 * kappa * logJ**2
    return jnp.where(ok, W, jnp.inf)


def growth_tensor(g_r, g_theta, e_r):
    """In-plane growth tensor G = g_r e_R⊗e_R + g_θ e_θ⊗e_θ (paper Eq. 8), e_r (..., 2) unit.

    Returns (..., 2, 2). For g_r = g_θ = g this is g·I.
    """
    e_t = jnp.stack([-e_r[..., 1], e_r[..., 0]], axis=-1)
    outer = lambda a: a[..., :, None] * a[..., None, :]  # noqa: E731
    return g_r[..., None, None] * outer(e_r) + g_theta[..., None, None] * outer(e_t)


def _inv_growth(g_r, g_theta, e_r):
    return growth_tensor(1.0 / g_r, 1.0 / g_theta, e_r)


def grown_energy_density(F, g_r, g_theta, e_r, mu, kappa):
    """Stored energy per unit reference area det(G)·W(F·G⁻¹) (MODEL.md).

    Args:
        F: (..., 2, 2) total deformation gradient.
        g_r, g_theta: (...) radial and circumferential growth ratios (> 0).
        e_r: (..., 2) unit radial direction of the reference frame where G is defined.
        mu, kappa: shear and bulk-like moduli (same units as the returned energy density).
    """
    Fe = F @ _inv_growth(g_r, g_theta, e_r)
    return g_r * g_theta * neo_hookean(Fe, mu, kappa)


def neo_hookean_near_identity(He, mu, kappa):
    """:func:`neo_hookean` of Fe = I + He, evaluated from He (..., 2, 2) without forming Fe:

        I1 − 3 = 2 tr He + |He|²,  J = 1 + tr He + det He,  ln J = log1p(tr He + det He),

    so the round-off of W is ε·|He|·(μ + κ|ln J|) instead of ε·(μ + κ|ln J|): what a stiff
    material that barely deforms (a confinement of μ_c/μ ~ 10⁴) needs for Newton's line search
    to see energy changes of ~10⁻¹³ μB². +inf if J ≤ 0."""
    t = He[..., 0, 0] + He[..., 1, 1]
    jm1 = t + _det2(He)
    ok = jm1 > -1.0
    logJ = jnp.log1p(jnp.where(ok, jm1, 0.0))
    W = 0.5 * mu * (2.0 * t + jnp.sum(He**2, axis=(-2, -1)) - 2.0 * logJ) + 0.5 * kappa * logJ**2
    return jnp.where(ok, W, jnp.inf)


def grown_energy_density_near_identity(D, g_r, g_theta, e_r, mu, kappa):
    """:func:`grown_energy_density` of F = I + D from the displacement gradient D (..., 2, 2):
    He = Fe − I = D·G⁻¹ + (G⁻¹ − I) with G⁻¹ − I = (1/g_r − 1) e_R⊗e_R + (1/g_θ − 1) e_θ⊗e_θ,
    then :func:`neo_hookean_near_identity`."""
    inv = _inv_growth(g_r, g_theta, e_r)
    He = D @ inv + growth_tensor(1.0 / g_r - 1.0, 1.0 / g_theta - 1.0, e_r)
    return g_r * g_theta * neo_hookean_near_identity(He, mu, kappa)


def cauchy_stress(F, g_r, g_theta, e_r, mu, kappa):
    """Cauchy stress of the grown neo-Hookean solid.

    σ = J⁻¹ P Feᵀ with P = ∂W/∂Fe = μ(Fe − Fe⁻ᵀ) + κ ln J Fe⁻ᵀ, and σ_zz = κ ln J / J.

    mu, kappa: scalars or arrays of the batch shape (...).

    Returns:
        (sigma (..., 2, 2), sigma_zz (...)) in the units of mu.
    """
    Fe = F @ _inv_growth(g_r, g_theta, e_r)
    J = _det2(Fe)
    J_safe = jnp.where(J > 0, J, 1.0)
    inv_T = jnp.stack(
        [
            jnp.stack([Fe[..., 1, 1], -Fe[..., 1, 0]], -1),
            jnp.stack([-Fe[..., 0, 1], Fe[..., 0, 0]], -1),
        ],
        -2,
    ) / J_safe[..., None, None]
    logJ = jnp.log(J_safe)
    mu_, kappa_ = jnp.asarray(mu)[..., None, None], jnp.asarray(kappa)[..., None, None]
    P = mu_ * (Fe - inv_T) + kappa_ * logJ[..., None, None] * inv_T
    sigma = P @ jnp.swapaxes(Fe, -1, -2) / J_safe[..., None, None]
    sigma_zz = kappa * logJ / J_safe
    bad = ~(J > 0)
    return jnp.where(bad[..., None, None], jnp.nan, sigma), jnp.where(bad, jnp.nan, sigma_zz)


def von_mises(sigma, sigma_zz):
    """Von Mises equivalent stress of a plane-strain state (σ (..., 2, 2), σ_zz (...))."""
    sxx, syy, sxy = sigma[..., 0, 0], sigma[..., 1, 1], sigma[..., 0, 1]
    return jnp.sqrt(
        0.5 * ((sxx - syy) ** 2 + (syy - sigma_zz) ** 2 + (sigma_zz - sxx) ** 2) + 3.0 * sxy**2
    )
