"""What a state looks like: scalar observables, per-element fields, ring averages, mode numbers.

Pure functions of a state y (2N,), the parameters and the growth; ``topo`` is the static
:class:`~jaxgrow.tube.params.TubeTopology`. Stresses are in units of μ, lengths of B.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..energy import deformation_gradients, mean_dilatation
from ..material import cauchy_stress, von_mises
from ..mesh import AnnulusMesh
from .params import Growth, TubeParams, TubeTopology

__all__ = ["observables", "element_fields", "ring_averages", "mode_number"]


def _jacobians(F):
    return F[:, 0, 0] * F[:, 1, 1] - F[:, 0, 1] * F[:, 1, 0]


def observables(topo: TubeTopology, y, params: TubeParams, growth: Growth) -> dict:
    """Scalars of a state (0-d arrays):

    inner_radius / outer_radius: mean |x| of the inner / outer surface nodes (units of B);
    min_J: smallest det F (total, must stay > 0); min_Je / max_Je: extreme elastic volume
    ratios det Fe = det F/(g_r g_θ) (≈ 1 for a nearly incompressible solid); min_wall_gap:
    smallest Rc − |x_i| over the outer nodes (> 0 always)."""
    x = params.X + y.reshape(-1, 2)
    F = deformation_gradients(x, topo.triangles, params.geom)
    J = _jacobians(F)
    Je = J / (growth.g_r * growth.g_theta)
    r_in = jnp.linalg.norm(x[topo.inner_nodes], axis=1)
    r_out = jnp.linalg.norm(x[topo.outer_nodes], axis=1)
    return {
        "inner_radius": jnp.mean(r_in),
        "outer_radius": jnp.mean(r_out),
        "min_J": jnp.min(J),
        "min_Je": jnp.min(Je),
        "max_Je": jnp.max(Je),
        "min_wall_gap": jnp.min(params.wall_radius - r_out),
    }


def element_fields(topo: TubeTopology, y, params: TubeParams, growth: Growth) -> dict:
    """Per-element fields ((E,) arrays): J, Je, sigma_rr, sigma_tt, sigma_rt, sigma_zz,
    von_mises (units of μ; polar components in the frame of the current centroid), and r
    (current centroid radius)."""
    x = params.X + y.reshape(-1, 2)
    F = deformation_gradients(x, topo.triangles, params.geom)
    if topo.quads is None:
        sig, szz = cauchy_stress(F, growth.g_r, growth.g_theta, params.geom.e_r,
                                 params.element_mu, params.element_kappa)
    else:  # shear part per triangle, the quad's pressure κ_q ln J̄/J̄ on both its triangles
        sig, szz = cauchy_stress(F, growth.g_r, growth.g_theta, params.geom.e_r,
                                 params.element_mu, 0.0)
        p = _quad_pressure(topo, F, params, growth)
        sig, szz = sig + p[:, None, None] * jnp.eye(2), szz + p
    xc = x[topo.triangles].mean(axis=1)
    r = jnp.linalg.norm(xc, axis=1)
    er = xc / r[:, None]
    et = jnp.stack([-er[:, 1], er[:, 0]], 1)
    srr = jnp.einsum("ei,eij,ej->e", er, sig, er)
    stt = jnp.einsum("ei,eij,ej->e", et, sig, et)
    srt = jnp.einsum("ei,eij,ej->e", er, sig, et)
    J = _jacobians(F)
    return dict(J=J, Je=J / (growth.g_r * growth.g_theta), sigma_rr=srr, sigma_tt=stt,
                sigma_rt=srt, sigma_zz=szz, von_mises=von_mises(sig, szz), r=r)


def _quad_pressure(topo: TubeTopology, F, params: TubeParams, growth: Growth):
    """(E,) the pressure-like stress κ_q ln J̄_q / J̄_q of each element's quad
    (:func:`jaxgrow.energy.quad_energy_u`: J̄_q = Σ|T_k| det F_k / Σ|T_k| det G_k)."""
    e = topo.quad_elements
    log_j, _, kappa_q, _ = mean_dilatation(params.geom.area[e], (growth.g_r * growth.g_theta)[e],
                                           _jacobians(F)[e] - 1.0, params.element_kappa[e])
    p_q = kappa_q * log_j / jnp.exp(log_j)
    return jnp.zeros(F.shape[0], F.dtype).at[e.ravel()].set(jnp.repeat(p_q, 2))


def ring_averages(mesh: AnnulusMesh, areas, fields: dict) -> dict:
    """Area-weighted averages of per-element ``fields`` over each radial element layer
    (NumPy; ``areas`` (E,) reference element areas). Returns (n_r,) arrays. Averaging over a
    layer also removes the pressure mode that alternates inside a quad."""
    w = np.asarray(areas)
    layer = mesh.element_layer
    tot = np.bincount(layer, weights=w, minlength=mesh.n_r)
    return {k: np.bincount(layer, weights=w * v, minlength=mesh.n_r) / tot
            for k, v in fields.items()}


def mode_number(mesh: AnnulusMesh, X, vector) -> int:
    """Dominant circumferential wavenumber n of a mode: the largest |FFT| coefficient (n ≥ 1)
    of the radial component of ``vector`` (2N,) at the inner-surface nodes, ordered by
    reference angle; X (N, 2) reference coordinates."""
    inner = np.asarray(mesh.inner_nodes)
    Xi = np.asarray(X)[inner]
    v = np.asarray(vector).reshape(-1, 2)[inner]
    theta = np.arctan2(Xi[:, 1], Xi[:, 0])
    order = np.argsort(theta)
    radial = np.sum(v * Xi, axis=1)[order] / np.linalg.norm(Xi, axis=1)[order]
    spec = np.abs(np.fft.rfft(radial))
    return int(np.argmax(spec[1:]) + 1)
