"""What an observation determines about a growth field: the Gauss–Newton report of a fit
(:func:`jaxgrow.inverse.fit`) and how the fitted tube sits on its wall.

With J̃ = ∂r̃/∂θ the whitened residuals' Jacobian at θ (forward mode), F = J̃ᵀJ̃/s² + λI
(s = σ_used/σ_obs, λ the regularisation) and Cov(θ) = F⁻¹ on the identifiable subspace. An
eigenvector v of F is not identifiable where λ_v ≤ rcond·λ_max or σ_v = λ_v^(−1/2) > max_sigma
(θ units: ln g); it is named as a unit vector in the field's parameters, and every parameter
loading on it (|v_i| > 0.01) gets σ = ∞.

For a confined axisymmetric tube the lumen sees only g_r·g_θ (r² = Rc² − g_r g_θ (B² − R²))
while the tube is on the wall; off it, the free tube's lumen is set mostly by g_θ, so which
direction is flat depends on whether the state touches the wall (:func:`wall_contact`).

For a two-layer tube on its wall (the ``layered`` field, θ = ln(g_i, g_o, M)) the
axisymmetric lumen follows from the grown area alone, π(Rc² − a²) = π g_i²(C² − A²) +
π g_o²(B² − C²), whatever the moduli: such a contour pins one combination of the layers'
growth and nothing of M. Only a non-axisymmetric (wrinkled) contour carries M.
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

__all__ = ["NonIdentifiableWarning", "describe_direction", "gauss_newton_report", "held_directions",
           "wall_contact"]


class NonIdentifiableWarning(UserWarning):
    """A parameter combination is not determined by the observation."""


def describe_direction(vec, field) -> str:
    """The direction ``vec`` (θ coordinates) as a unit vector in the field's named parameters,
    its largest coefficient positive: "-0.707·ln g_r +0.707·ln g_theta"."""
    v = np.asarray(vec, dtype=float) / np.linalg.norm(vec)
    v = v * np.sign(v[np.argmax(np.abs(v))])
    terms = [f"{c:+.3f}·{('ln ' + n) if m else n}" for c, n, m in
             zip(v, field.names, field.log_mask) if abs(c) > 1e-3]
    return " ".join(terms)


def gauss_newton_report(problem, theta, y, noise, rcond: float, max_sigma: float) -> dict:
    """The Gauss–Newton matrix of ``problem`` (an :class:`jaxgrow.inverse.InverseProblem`) at
    θ with equilibrium ``y``: eigenvalues (K,) ascending, eigenvectors (K, K) as columns,
    ``bad`` (K,) mask of the non-identifiable ones, ``cov`` (K, K) Cov(θ) on the identifiable
    subspace, ``sigma_theta`` (K,) (∞ where a parameter loads on a bad direction) and
    ``non_identifiable``: one dict per bad direction (combination, eigenvalue,
    relative_eigenvalue, sigma_along, vector_theta)."""
    field = problem.field
    J = np.asarray(problem._jac(theta, y))  # whitened residuals (n_r, K)
    s = 1.0 if noise is None else float(noise) / problem.obs.noise
    F = (J.T @ J) / s**2 + problem.reg * np.eye(field.n_params)
    lam, V = np.linalg.eigh(F)
    lam_max = max(lam.max(), np.finfo(float).tiny)
    bad = (lam <= rcond * lam_max) | (1.0 / np.sqrt(np.maximum(lam, 1e-300)) > max_sigma)
    inv = np.where(bad, 0.0, 1.0 / np.where(bad, 1.0, lam))
    cov = (V * inv) @ V.T
    loads = (np.abs(V[:, bad]) > 1e-2).any(axis=1) if bad.any() else np.zeros(field.n_params, bool)
    sigma_theta = np.where(loads, np.inf, np.sqrt(np.diag(cov)))
    non_id = [{"combination": describe_direction(V[:, k], field), "eigenvalue": float(lam[k]),
               "relative_eigenvalue": float(lam[k] / lam_max),
               "sigma_along": float(1.0 / math.sqrt(lam[k])) if lam[k] > 0 else float("inf"),
               "vector_theta": V[:, k].tolist()} for k in np.flatnonzero(bad)]
    return {"eigenvalues": lam, "eigenvectors": V, "bad": bad, "cov": cov,
            "sigma_theta": sigma_theta, "non_identifiable": non_id}


def wall_contact(problem, y) -> dict:
    """How the outer surface of the state ``y`` (2N,) sits on the wall: ``n_outer`` nodes,
    ``n_in_contact`` of them within the barrier distance ``dhat`` of it, and the smallest and
    largest gap Rc − |x| (``min_gap``, ``max_gap``; units of B)."""
    x = np.asarray(problem.params.X + jnp.reshape(y, (-1, 2)))[np.asarray(problem.tube.outer_nodes)]
    gap = float(problem.params.wall_radius) - np.linalg.norm(x, axis=1)
    dhat = float(problem.params.dhat)
    return {"n_outer": int(gap.size), "n_in_contact": int(np.sum(gap < dhat)),
            "min_gap": float(gap.min()), "max_gap": float(gap.max()), "dhat": dhat}


def held_directions(problem, theta, y, noise, rcond, max_sigma, hold):
    """(P, names) at the start θ₀ of a fit: P (K, K) projects onto the directions identifiable
    there and ``names`` describes the others, which the fit then holds fixed; (I, []) when
    ``hold`` is off, or when no direction (or every one) is identifiable."""
    rep = gauss_newton_report(problem, theta, y, noise, rcond, max_sigma) if hold else None
    if rep is None or not rep["bad"].any() or rep["bad"].all():
        return np.eye(problem.field.n_params), []
    V = rep["eigenvectors"][:, ~rep["bad"]]
    return V @ V.T, [d["combination"] for d in rep["non_identifiable"]]
