"""Growth fields with a few parameters → per-element (g_r, g_θ) (a :class:`~jaxgrow.model.Growth`).

Every field is written in log space, so growth stays positive for any real parameter vector θ
(the optimiser works on θ unconstrained):

- ``uniform``      θ = [ln g]:                       g_r = g_θ = g.
- ``anisotropic``  θ = [ln g_r, ln g_θ]:             uniform, different radial and hoop growth.
- ``radial:K``     θ = [c_0 … c_{K−1}]:              ln g(R) = Σ_k c_k P_k(ξ), ξ = 2(R − A)/(B − A) − 1,
                   P_k the Legendre polynomials (isotropic; c_0 = ln of the wall mean).
- ``fourier:K``    θ = [ln g_0, a_1, b_1, … a_K, b_K]: ln g(Θ) = ln g_0 + Σ_k a_k cos kΘ + b_k sin kΘ
                   (isotropic; for small amplitudes g ≈ g_0 (1 + Σ a_k cos kΘ + b_k sin kΘ)).
- ``layered``      θ = [ln g_inner, ln g_outer, ln M]:  a two-layer tube (a mesh with one
                   interface, :func:`jaxgrow.mesh.annulus_mesh` ``interfaces=``): each layer's
                   isotropic growth, and the inner layer's modulus ratio M = μ_inner/μ_outer,
                   which :meth:`GrowthField.material_params` puts into the tube's parameters
                   (μ and κ of the inner layer's elements scale with M together).

For all but ``layered``, R and Θ are the reference polar coordinates of the centre of each mesh *quad* (the mean of its
triangles' centroids, ``params.geom``), and all triangles of a quad get the same growth. That
matters: the crossed quad's centre is a singular vertex, where the P1 divergences of the four
triangles obey one alternating relation, so a growth (volume) target that differs between them
at O(amp·Δθ) cannot be met by a nearly incompressible solid (κ/μ = 3e4) and makes the
equilibrium needlessly stiff (Newton stalls). Fields follow the material and are
differentiable in the geometry. ``natural()`` maps θ to
the parameters a user reads (g instead of ln g); ``from_natural()`` is its inverse.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .model import Growth, TubeParams

__all__ = ["GrowthField", "uniform", "anisotropic", "radial", "fourier", "layered", "parse_field"]


@dataclasses.dataclass(frozen=True)
class GrowthField:
    """A parametrised growth field (static description; θ is a (n_params,) array).

    Attributes:
        kind: "uniform" | "anisotropic" | "radial" | "fourier" | "layered"; order: K (0 when
            unused).
        names: natural parameter names, e.g. ("g",) or ("g0", "a1", "b1", …).
        log_mask: (n_params,) bool, True where the natural parameter is exp(θ_i).
    """

    kind: str
    order: int
    names: tuple
    log_mask: tuple

    @property
    def n_params(self) -> int:
        return len(self.names)

    @property
    def spec(self) -> str:
        return self.kind if self.kind in ("uniform", "anisotropic") else f"{self.kind}:{self.order}"

    def natural(self, theta):
        """Natural parameters (g's, amplitudes) from θ (n_params,)."""
        theta = jnp.asarray(theta, jnp.float64)
        return jnp.where(jnp.asarray(self.log_mask), jnp.exp(theta), theta)

    def from_natural(self, values):
        """θ from natural parameters (growth ratios must be > 0)."""
        v = np.asarray(values, dtype=float)
        if v.shape != (self.n_params,):
            raise ValueError(f"{self.spec} needs {self.n_params} values {self.names}; got shape {v.shape}")
        mask = np.asarray(self.log_mask)
        if np.any(v[mask] <= 0):
            raise ValueError(f"growth ratios must be > 0; got {dict(zip(self.names, v))}")
        return jnp.asarray(np.where(mask, np.log(np.where(mask, v, 1.0)), v))

    def natural_jacobian(self, theta):
        """(n_params,) d natural / d θ (diagonal), for transforming covariances."""
        theta = jnp.asarray(theta, jnp.float64)
        return jnp.where(jnp.asarray(self.log_mask), jnp.exp(theta), 1.0)

    def growth(self, theta, params: TubeParams, mesh, ab=None) -> Growth:
        """Per-element Growth (E,) from θ on ``mesh``'s topology (element e lies in quad
        e mod n_θ·n_r); ab = A/B of ``params`` (default mesh.ab; for ξ of ``radial``)."""
        theta = jnp.asarray(theta, jnp.float64)
        if self.kind == "layered":
            g = jnp.where(jnp.asarray(_inner_elements(mesh)), jnp.exp(theta[0]), jnp.exp(theta[1]))
            return Growth(g_r=g, g_theta=g)
        if mesh.is_banded:
            raise ValueError("growth fields are defined on annulus_mesh quads; a banded mesh "
                             "(banded_annulus_mesh) is not supported")
        ab = mesh.ab if ab is None else ab
        nq = mesh.n_theta * mesh.n_r
        quad = np.arange(mesh.n_elements) % nq
        def qmean(v):
            s = jax.ops.segment_sum(v, quad, nq) / (mesh.n_elements // nq)
            return s[quad]
        R = qmean(params.geom.radius)
        if self.kind == "uniform":
            g = jnp.exp(theta[0]) * jnp.ones_like(R)
            return Growth(g_r=g, g_theta=g)
        if self.kind == "anisotropic":
            one = jnp.ones_like(R)
            return Growth(g_r=jnp.exp(theta[0]) * one, g_theta=jnp.exp(theta[1]) * one)
        if self.kind == "radial":
            xi = 2.0 * (R - ab) / (1.0 - ab) - 1.0
            p_prev, p = jnp.ones_like(xi), xi
            logg = theta[0] * p_prev
            for k in range(1, self.order):
                logg = logg + theta[k] * p
                p_prev, p = p, ((2 * k + 1) * xi * p - k * p_prev) / (k + 1)
            g = jnp.exp(logg)
            return Growth(g_r=g, g_theta=g)
        if self.kind == "fourier":
            e = params.geom.e_r
            ang = jnp.arctan2(qmean(e[:, 1]), qmean(e[:, 0]))
            logg = theta[0] * jnp.ones_like(R)
            for k in range(1, self.order + 1):
                logg = logg + theta[2 * k - 1] * jnp.cos(k * ang) + theta[2 * k] * jnp.sin(k * ang)
            g = jnp.exp(logg)
            return Growth(g_r=g, g_theta=g)
        raise AssertionError(self.kind)

    def material_params(self, theta, params: TubeParams, mesh) -> TubeParams:
        """``params`` with the moduli θ sets: for ``layered``, stiffness_e = M = exp(θ₂) on
        the inner layer's elements and 1 on the outer layer's (so stresses are in units of
        the outer layer's μ); every other field leaves ``params`` as they are."""
        if self.kind != "layered":
            return params
        theta = jnp.asarray(theta, jnp.float64)
        stiffness = jnp.where(jnp.asarray(_inner_elements(mesh)), jnp.exp(theta[2]), 1.0)
        return dataclasses.replace(params, stiffness=stiffness)


def _inner_elements(mesh) -> np.ndarray:
    """(E,) bool: the elements of the inner layer of a two-layer mesh; ``ValueError`` for a
    mesh with no interface or more than one."""
    if len(mesh.interface_rings) != 1:
        raise ValueError(f"the layered field needs a mesh with one layer interface (an inner "
                         f"layer: annulus_mesh(..., interfaces=(C,))); this mesh has "
                         f"{len(mesh.interface_rings)}")
    return mesh.material_layer() == 0


def uniform() -> GrowthField:
    return GrowthField("uniform", 0, ("g",), (True,))


def anisotropic() -> GrowthField:
    return GrowthField("anisotropic", 0, ("g_r", "g_theta"), (True, True))


def radial(K: int) -> GrowthField:
    """ln g(R) = Σ_{k<K} c_k P_k(ξ); K ≥ 1 (K = 1 is uniform)."""
    if int(K) != K or not 1 <= K <= 8:
        raise ValueError(f"radial:K needs an integer K in [1, 8]; got {K}")
    return GrowthField("radial", int(K), tuple(f"c{k}" for k in range(int(K))),
                       (False,) * int(K))


def fourier(K: int) -> GrowthField:
    """ln g(Θ) = ln g0 + Σ_{k=1..K} a_k cos kΘ + b_k sin kΘ; K ≥ 1."""
    if int(K) != K or not 1 <= K <= 16:
        raise ValueError(f"fourier:K needs an integer K in [1, 16]; got {K}")
    names = ("g0",) + tuple(n for k in range(1, int(K) + 1) for n in (f"a{k}", f"b{k}"))
    return GrowthField("fourier", int(K), names, (True,) + (False,) * (2 * int(K)))


def layered() -> GrowthField:
    """θ = [ln g_inner, ln g_outer, ln M] of a two-layer tube (module doc)."""
    return GrowthField("layered", 0, ("g_inner", "g_outer", "mu_ratio"), (True, True, True))


def parse_field(spec: str) -> GrowthField:
    """"uniform" | "anisotropic" | "radial:K" | "fourier:K" | "layered" → GrowthField
    (ValueError if not)."""
    spec = str(spec).strip()
    if spec == "uniform":
        return uniform()
    if spec == "layered":
        return layered()
    if spec == "anisotropic":
        return anisotropic()
    kind, _, k = spec.partition(":")
    if kind in ("radial", "fourier") and k.isdigit():
        return (radial if kind == "radial" else fourier)(int(k))
    raise ValueError(f"--params must be uniform, anisotropic, radial:K, fourier:K or layered; "
                     f"got {spec!r}")
