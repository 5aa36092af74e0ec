"""Compliant confinement: the tube inside an elastic annulus, bonded to it or sliding in it.

A tumour grown in agarose gel, or a duct in its stroma, pushes a compliant confinement rather
than a rigid wall. The confinement here is a neo-Hookean annulus of shear modulus μ_c = m·μ
(κ_c/μ_c = κ/μ up to m = KAPPA_CAP, nearly incompressible like the tube), reference radii
B ≤ R ≤ D, that does not grow (growth share 0) and whose outer surface R = D is traction
free. In the FE model it is one more material layer of the mesh, so the tube and the
confinement share the node ring R = B: they are **bonded** (no sliding, no separation). The axisymmetric state is
that of a frictionless elastic confinement too (no shear acts on a circle), which
:func:`jaxgrow.theory.layered_state` gives in closed form with ``mu_confinement=m`` and
``confinement_outer=D``; as m → ∞ it is the rigid wall's.

**Frictionless** (:class:`ElasticContactTube`, mesh :func:`sliding_mesh`): the tube and the
confinement are two bodies, the tube free to slide on, and to leave, the confinement's inner
surface Rc ≤ R. Their mesh is one ring-structured mesh whose cell layer between R = 1 and
R = Rc holds no elements; Rc = 1 + δh for an initial gap δ > 0, and with none the two
surfaces are 10⁻⁹ B apart (:data:`SEPARATION`) and the solve starts from the tube scaled
about the centre until each of its nodes lies 2d̂_s (d̂_s the contact barrier's range) inside
the confinement's polygon, so that the barrier is not active in the start state; the tube
then touches its confinement as soon as it grows. Contact is the IPC
point–edge barrier and CCD of self-contact (:mod:`jaxgrow.self_contact`) between the tube's
outer surface and the confinement's inner one (nodes of each against edges of the other),
beside the tube's inner surface on itself: frictionless, as the barrier acts along each
pair's distance. The assembly is free (its rigid translations and rotation are projected out
of the Newton steps); the tube's rotation inside the confinement costs nothing either, which
the Hessian's diagonal shift keeps solvable. Detachment is measured from the confinement's
deformed inner surface (:meth:`ElasticContactTube.contact_record`). Frictionless holds for
the barrier's law; the faceted surfaces add a resistance of their own where their cell
counts are equal: the two polygons interlock like gears, and turning the tube by half a
cell against its confinement costs energy. So the confinement has, by default,
:data:`CONFINEMENT_REFINEMENT` times the tube's cells around (:func:`sliding_mesh`'s
``confinement_n_theta``): facets of a quarter of the sagitta, which cut that resistance
fivefold on 64 cells and keep the tube's n_θ-fold symmetry (the layers guide, "The tube
sliding in its confinement").

Mesh: the tube's rings are those of :func:`jaxgrow.mesh.annulus_mesh` (graded toward A,
an interface ring per layer); the confinement's rings are spaced geometrically,
R_k = Rc (D/Rc)^{k/n_c}, so its cells keep the aspect ratio of the tube's outermost ones as they
widen with R. The default n_c makes them square for n_θ cells around: n_c = ⌈ln D / (2π/n_θ)⌉
(a sliding confinement of 2 n_θ cells around has the same rings, its cells twice as long
radially as around).
"""

from __future__ import annotations

import dataclasses
import math

import jax.numpy as jnp
import numpy as np

from . import theory
from .contact_tube import ContactTube
from .layers import Layers, fitted_radial_positions
from .mesh import AnnulusMesh, annulus_mesh
from .model import ConfinedTube
from .tube.contact import ring_nodes
from .tube.events import DETACH_THRESHOLD, path_events

__all__ = ["Confinement", "CONFINEMENT_CHOICES", "confined_radial_positions",
           "confined_mesh", "sliding_mesh", "BondedTube", "BondedContactTube",
           "ElasticContactTube", "CONFINEMENT_REFINEMENT", "FREE_WALL_RADIUS", "KAPPA_CAP",
           "SEPARATION"]

#: ``--confinement`` choices: a rigid wall, a frictionless elastic annulus, a bonded one.
CONFINEMENT_CHOICES = ("rigid", "elastic", "bonded")

#: Largest κ_c/κ of the confinement: κ_c = κ·min(μ_c/μ, KAPPA_CAP). A stiffer κ_c puts the
#: Hessian's condition number past what Newton resolves (with κ/μ = 3·10⁴ its residual stalls
#: at ~4·10⁻⁷ for μ_c/μ = 10⁴); the capped confinement is still nearly incompressible:
#: κ_c/μ_c ≥ 3·10³ (Poisson's ratio ≥ 0.4998) up to μ_c/μ = 10⁴ at κ/μ = 3·10⁴.
KAPPA_CAP = 1e3

#: Reference distance (units of B) between the tube's outer surface and a sliding
#: confinement's inner surface when there is no gap: the two node rings are distinct and
#: every element of both bodies keeps its area; the solve starts from the tube shrunk out of
#: the contact barrier's reach (:meth:`ElasticContactTube.initial_displacement`).
SEPARATION = 1e-9

#: Cells around a sliding confinement per cell of the tube (:func:`sliding_mesh`'s default):
#: 2 n_θ facets, each with a quarter of the tube's sagitta, every other vertex facing one of
#: the tube's, so the mesh keeps the tube's n_θ-fold symmetry. (Counts with no common factor
#: but 2, such as n_θ + 2, do not interlock at all, but their beat is a mode-2 imperfection of
#: the contact, which a tube past an instability follows off the axisymmetric branch.)
CONFINEMENT_REFINEMENT = 2

#: Radius (units of D) of the model's rigid wall, far enough that its barrier (range d̂ ≪ D)
#: never acts: the outer surface R = D is then traction free.
FREE_WALL_RADIUS = 1e3


@dataclasses.dataclass(frozen=True)
class Confinement:
    """An elastic confinement B ≤ R ≤ D (frozen configuration).

    Attributes:
        mu: μ_c/μ (relative to the tube's outer layer), finite and > 0.
        outer: D/B > 1, the confinement's outer radius.
        cells: radial cells across the confinement (None: square cells, see the module doc).
    """

    mu: float
    outer: float = 4.0
    cells: int | None = None

    def __post_init__(self):
        object.__setattr__(self, "mu", float(self.mu))
        object.__setattr__(self, "outer", float(self.outer))
        if not (math.isfinite(self.mu) and self.mu > 0):
            raise ValueError(f"the confinement's modulus ratio μ_c/μ must be finite and > 0; "
                             f"got {self.mu}")
        if not (math.isfinite(self.outer) and self.outer > 1.0):
            raise ValueError(f"the confinement's outer radius D/B must be > 1; got {self.outer}")
        if self.cells is not None and (int(self.cells) != self.cells or self.cells < 1):
            raise ValueError(f"the confinement's radial cells must be an integer ≥ 1; "
                             f"got {self.cells}")

    def radial_cells(self, n_theta: int) -> int:
        """n_c: the given ``cells``, else ⌈ln D / (2π/n_θ)⌉ (square cells)."""
        if self.cells is not None:
            return int(self.cells)
        return max(1, math.ceil(math.log(self.outer) / (2.0 * math.pi / n_theta) - 1e-9))

    def material_layers(self, ab: float, layers: Layers | None = None,
                        inner_radius: float | None = None) -> Layers:
        """The mesh's layers: the tube's (``layers``, None: one material) and the confinement
        (modulus ``mu``, growth share 0) outside the interface R = B = 1; with
        ``inner_radius`` Rc > 1 the confinement starts at Rc, after an empty layer 1 ≤ R ≤ Rc
        (:func:`sliding_mesh`)."""
        tube = Layers(radii=(), mu=(1.0,), share=(1.0,)) if layers is None else layers
        if inner_radius is None:
            return Layers(radii=(*tube.radii, 1.0), mu=(*tube.mu, self.mu),
                          share=(*tube.share, 0.0))
        return Layers(radii=(*tube.radii, 1.0, float(inner_radius)),
                      mu=(*tube.mu, 1.0, self.mu), share=(*tube.share, 0.0, 0.0))

    def describe(self, n_theta: int, kind: str = "bonded") -> dict:
        """JSON-ready description (for results files): ``cells`` radial, and for a sliding
        (``kind`` "elastic") confinement its default ``cells_around`` (:func:`sliding_mesh`)."""
        out = {"kind": kind, "mu_relative": self.mu, "outer": self.outer,
               "cells": self.radial_cells(n_theta)}
        if kind == "elastic":
            out["cells_around"] = CONFINEMENT_REFINEMENT * n_theta
        return out


def confined_radial_positions(ab: float, n_r: int, grading: float, confinement: Confinement,
                              n_theta: int, interfaces=()) -> np.ndarray:
    """(n_r + n_c + 1,) ring radii: the tube's n_r graded cells A ≤ R ≤ 1 (with ``interfaces``,
    :func:`jaxgrow.layers.fitted_radial_positions`), then R_k = D^{k/n_c}, k = 1 … n_c."""
    tube, _ = fitted_radial_positions(ab, n_r, grading, interfaces)
    n_c = confinement.radial_cells(n_theta)
    k = np.arange(1, n_c + 1)
    return np.concatenate([tube, confinement.outer ** (k / n_c)])


def confined_mesh(ab: float, confinement: Confinement, n_theta: int = 128, n_r: int = 16,
                  grading: float = 1.5, pattern: str = "alternating",
                  layers: Layers | None = None) -> AnnulusMesh:
    """The tube A ≤ R ≤ 1 and its confinement 1 ≤ R ≤ D as one mesh (units of B), with a
    node ring on every interface of ``confinement.material_layers(ab, layers)``."""
    tube_interfaces = () if layers is None else layers.radii
    R = confined_radial_positions(ab, n_r, grading, confinement, n_theta, tube_interfaces)
    return annulus_mesh(ab, n_theta, len(R) - 1, pattern=pattern, grading=grading,
                        interfaces=(*tube_interfaces, 1.0), radii=R)


def sliding_mesh(ab: float, confinement: Confinement, n_theta: int = 128, n_r: int = 16,
                 grading: float = 1.5, pattern: str = "alternating",
                 layers: Layers | None = None, gap: float = 0.0,
                 confinement_n_theta: int | None = None) -> AnnulusMesh:
    """The tube A ≤ R ≤ 1 and its confinement Rc ≤ R ≤ D as two bodies of one mesh (units
    of B; the module doc): node rings as :func:`confined_mesh`'s, the confinement's from Rc,
    and no elements between R = 1 and R = Rc = 1 + max(gap·(1 − A/B), SEPARATION).

    ``confinement_n_theta`` (even, ≥ 16; None: :data:`CONFINEMENT_REFINEMENT`·n_θ) is the
    confinement's count of cells around; its rings are those of n_θ (``confinement.cells``,
    else :meth:`Confinement.radial_cells` of n_θ), whatever its count. Two surfaces of equal
    count interlock like gears: turning one against the other by half a cell moves the
    polygons' facets by their sagitta, R(1 − cos(π/n_θ)), and where that exceeds the
    barrier's reach d̂_s (on 64 cells around, not on 128) the discrete contact resists
    sliding. A confinement of 2 n_θ cells has facets of a quarter of that sagitta and resists
    about a fifth as much, and every other one of its vertices faces one of the tube's, so
    the assembly keeps the tube's n_θ-fold symmetry. Counts n_θ and n_θ + 2 are out of step
    everywhere but at gcd = 2 places: the resistance all but vanishes, but the beat is a
    mode-2 imperfection of the contact and the tube's vertices sit on the confinement's
    facets, lowering the lumen by up to their sagitta (the layers guide measures all three).
    With two counts the mesh has ``ring_counts`` (the tube's n_θ on its rings, the
    confinement's count on its own) and ``n_theta`` is the tube's count;
    ``confinement_n_theta=n_theta`` gives one ring-structured mesh of one count."""
    if pattern == "crossed":
        raise ValueError("a sliding confinement's mesh needs pattern 'alternating' or "
                         "'one-way' (a crossed quad's centre node would be left without "
                         "elements in the empty cell layer)")
    rc = 1.0 + max(gap * (1.0 - ab), SEPARATION)
    if not confinement.outer > rc:
        raise ValueError(f"the confinement's outer radius D = {confinement.outer:g} must "
                         f"exceed its inner radius Rc = {rc:g}")
    tube_interfaces = () if layers is None else layers.radii
    tube, _ = fitted_radial_positions(ab, n_r, grading, tube_interfaces)
    if confinement_n_theta is None:
        confinement_n_theta = CONFINEMENT_REFINEMENT * n_theta
    if int(confinement_n_theta) == n_theta:
        n_c = confinement.radial_cells(n_theta)
        k = np.arange(n_c + 1)
        R = np.concatenate([tube, rc * (confinement.outer / rc) ** (k / n_c)])
        full = annulus_mesh(ab, n_theta, len(R) - 1, pattern=pattern, grading=grading,
                            interfaces=(*tube_interfaces, 1.0, rc), radii=R)
        keep = full.element_layer != n_r  # the cell layer 1 ≤ R ≤ Rc
        return dataclasses.replace(full, triangles=full.triangles[keep],
                                   element_layer=full.element_layer[keep])
    return _two_count_mesh(ab, confinement, n_theta, int(confinement_n_theta), tube,
                           tube_interfaces, rc, grading, pattern)


def _two_count_mesh(ab, confinement, n_theta, n_conf, tube_radii, tube_interfaces, rc,
                    grading, pattern) -> AnnulusMesh:
    """:func:`sliding_mesh` with n_conf cells around the confinement: the tube's mesh and the
    confinement's, each an :func:`annulus_mesh`, side by side; the triangles ordered as one
    annulus_mesh orders them (every quad's first triangle, then every second one: the
    layout the per-quad volumetric term pairs)."""
    if n_conf < 16 or n_conf % 2:
        raise ValueError(f"the confinement's cells around must be an even integer ≥ 16; "
                         f"got {n_conf}")
    body = annulus_mesh(ab, n_theta, len(tube_radii) - 1, pattern=pattern, grading=grading,
                        interfaces=tube_interfaces, radii=tube_radii)
    n_c, D = confinement.radial_cells(n_theta), confinement.outer
    R = rc * (D / rc) ** (np.arange(n_c + 1) / n_c)
    conf = annulus_mesh(rc / D, n_conf, n_c, pattern=pattern, radii=R / D)
    n_r, n_t = len(tube_radii) - 1, body.n_nodes
    halves = [np.split(m.triangles + o, 2) for m, o in ((body, 0), (conf, n_t))]
    layers = [np.split(m.element_layer + o, 2) for m, o in ((body, 0), (conf, n_r + 1))]
    counts = (n_theta,) * (n_r + 1) + (n_conf,) * (n_c + 1)
    return AnnulusMesh(
        nodes=np.concatenate([body.nodes, D * conf.nodes]),
        triangles=np.concatenate([halves[0][0], halves[1][0], halves[0][1], halves[1][1]]),
        inner_edges=body.inner_edges, outer_edges=conf.outer_edges + n_t,
        inner_nodes=body.inner_nodes, outer_nodes=conf.outer_nodes + n_t,
        element_layer=np.concatenate([layers[0][0], layers[1][0], layers[0][1], layers[1][1]]),
        ab=float(ab), n_theta=n_theta, n_r=len(counts) - 1, pattern=pattern,
        grading=float(grading), ring_counts=counts,
        ring_radii=np.concatenate([tube_radii, R]),
        interface_rings=(*body.interface_rings, n_r, n_r + 1))


class _Bonded:
    """The bonded-confinement part of :class:`BondedTube` and :class:`BondedContactTube`:
    the confinement as the outermost material layer, the rigid wall moved out of reach."""

    free_body = True
    near_identity = True

    def __init__(self, mesh: AnnulusMesh, confinement: Confinement,
                 layers: Layers | None = None, **kwargs):
        if "gap" in kwargs:
            raise TypeError("a bonded confinement has no gap to its tube")
        self.confinement, self.tube_layers = confinement, layers
        outer = float(mesh.layer_radii()[-1])
        if abs(outer - confinement.outer) > 1e-12:
            raise ValueError(f"the mesh's outer radius {outer:g} is not the confinement's "
                             f"D = {confinement.outer:g}: build it with confined_mesh")
        gap = (FREE_WALL_RADIUS * confinement.outer - 1.0) / (1.0 - mesh.ab)
        full = self._material_layers(mesh, confinement, layers)
        stiffness, _ = full.element_values(mesh)
        outside = mesh.material_layer() == full.n_layers - 1
        self._bulk = np.where(outside, min(confinement.mu, KAPPA_CAP), stiffness)
        super().__init__(mesh, gap=gap, layers=full, **kwargs)
        # the residual's round-off floor rises with the stiffest bulk modulus (the
        # confinement's, up to KAPPA_CAP times the tube's); the floor test still asks that
        # the full Newton step be at round-off (jaxgrow.solvers.newton)
        self.options = self.options._replace(
            floor_rtol=self.options.floor_rtol * max(1.0, float(np.max(self._bulk))))

    def _material_layers(self, mesh, confinement, layers):
        return confinement.material_layers(mesh.ab, layers)

    def make_params(self, mesh: AnnulusMesh | None = None, gap: float | None = None):
        """:meth:`jaxgrow.model.ConfinedTube.make_params` with the confinement's capped κ."""
        return dataclasses.replace(super().make_params(mesh, gap),
                                   bulk_stiffness=jnp.asarray(self._bulk, jnp.float64))

    def inner_radius_closed_form(self, g: float) -> float:
        """a/B of the closed-form axisymmetric state (:func:`jaxgrow.theory.layered_state`)."""
        return float(theory.layered_state(g, self.mesh.ab, self.tube_layers, 0.0,
                                          self.confinement.mu, self.confinement.outer).a)


class BondedTube(_Bonded, ConfinedTube):
    """A (possibly layered) tube bonded inside an elastic confinement (the module doc).

    Args:
        mesh: :func:`confined_mesh` of the same ``confinement`` and ``layers``.
        confinement: the :class:`Confinement`.
        layers: the tube's own layers (:class:`jaxgrow.layers.Layers`) or None.
        **kwargs: :class:`jaxgrow.model.ConfinedTube`'s options (no ``gap``).
    """


class BondedContactTube(_Bonded, ContactTube):
    """:class:`BondedTube` with self-contact of the boundary
    (:class:`jaxgrow.contact_tube.ContactTube`'s options in ``kwargs``). Its events have no
    detachment: a bonded tube cannot leave its confinement."""

    def events(self, path, closure_fraction: float = 0.01, crease_angle_deg: float = 90.0,
               **_):
        """:func:`jaxgrow.tube.events.path_events` with no detachment and the lumen's
        closure measured against π A² (the tube touches its confinement from g = 1)."""
        return path_events(path.g, path.extra, self.mesh.ab, math.inf, closure_fraction,
                           crease_angle_deg, g_contact=1.0)


class ElasticContactTube(_Bonded, ContactTube):
    """A (possibly layered) tube in frictionless contact with an elastic confinement, free to
    slide on and to leave its inner surface (the module doc).

    Args:
        mesh: :func:`sliding_mesh` of the same ``confinement`` and ``layers`` (it carries the
            initial gap).
        confinement: the :class:`Confinement`.
        layers: the tube's own layers (:class:`jaxgrow.layers.Layers`) or None.
        **kwargs: :class:`jaxgrow.contact_tube.ContactTube`'s options (no ``gap``).
    """

    def __init__(self, mesh: AnnulusMesh, confinement: Confinement,
                 layers: Layers | None = None, **kwargs):
        rings, R = mesh.interface_rings, mesh.layer_radii()
        if len(rings) < 2 or abs(R[rings[-2]] - 1.0) > 1e-12 or not R[rings[-1]] > 1.0 \
                or rings[-1] != rings[-2] + 1:
            raise ValueError("an elastic confinement's mesh has the tube's outer surface R = 1 "
                             "and the confinement's inner one Rc > 1 as its last two interface "
                             "rings: build it with sliding_mesh")
        self.tube_ring, self.confinement_ring = int(rings[-2]), int(rings[-1])
        #: the tube's nodes are the mesh's first n_tube_nodes (its rings 0 … tube_ring)
        self.n_tube_nodes = int(ring_nodes(mesh, self.tube_ring)[-1]) + 1
        # in contact: the tube's inner and outer surface, the confinement's inner surface
        self.contact_rings = (self.tube_ring, self.confinement_ring)
        #: Rc (units of B): the confinement's reference inner radius
        self.confinement_radius = float(R[rings[-1]])
        super().__init__(mesh, confinement, layers, **kwargs)

    def initial_displacement(self, params=None):
        """Start point at g = 1: zero where every node of the tube lies at least 2d̂_s inside
        every edge line of the confinement's polygon, else the tube scaled about the centre
        until it does (:meth:`state_of_tube`'s λ): no contact pair is active at the start."""
        params = self.params if params is None else params
        X = np.asarray(params.X)
        n_tube = self.n_tube_nodes
        scale = self._inside_scale(X[:n_tube], X)
        y = np.zeros_like(X)
        y[:n_tube] = (scale - 1.0) * X[:n_tube]
        return jnp.asarray(y.ravel())

    def _inside_scale(self, x_tube, X) -> float:
        """λ = min(1, (a − 2d̂_s)/max_{p,k} p·n_k) for tube positions x_tube (N_t, 2), a the
        apothem of the confinement's reference polygon (nodes X of its inner ring) and n_k
        its edges' outward normals."""
        a = X[ring_nodes(self.mesh, self.confinement_ring)]
        e = np.roll(a, -1, axis=0) - a
        normal = np.stack([e[:, 1], -e[:, 0]], 1) / np.linalg.norm(e, axis=1)[:, None]
        apothem = float(np.min(np.sum(a * normal, axis=1)))
        reach = float(np.max(x_tube @ normal.T))
        return min(1.0, (apothem - 2.0 * self.contact_dhat) / reach)

    def state_of_tube(self, y_tube) -> np.ndarray:
        """(2N,) a state of the assembly from y_tube (2N_t,), a state of the tube alone on its
        own mesh (:func:`jaxgrow.mesh.annulus_mesh` of the same rings, whose N_t nodes are
        this mesh's first ones, e.g. a rigid-wall state), with the confinement at rest.

        A tube that touches a circle of radius Rc pokes out of the confinement's polygon
        between its vertices (by up to its sagitta Rc(1 − cos(π/n))), and a node started
        outside would be held there by the barrier, inside the confinement. So the tube's
        positions are scaled about the centre by λ = min(1, min_p (a − 2d̂_s)/max_k p·n_k),
        a the polygon's apothem and n_k its edges' outward normals: every tube node then lies
        at least 2d̂_s inside every edge's line (as in :meth:`initial_displacement`)."""
        y_tube = np.asarray(y_tube, float).ravel()
        n_tube = self.n_tube_nodes
        if y_tube.size != 2 * n_tube:
            raise ValueError(f"a state of the tube alone has {2 * n_tube} entries (its "
                             f"{n_tube} nodes); got {y_tube.size}")
        X = np.asarray(self.params.X)
        x = X[:n_tube] + y_tube.reshape(-1, 2)
        y = np.zeros(self.mesh.n_dofs)
        y[:2 * n_tube] = (self._inside_scale(x, X) * x - X[:n_tube]).ravel()
        return y

    def turning_bodies(self) -> tuple:
        """The tube's nodes and the confinement's: frictionless on a circle, the tube turns
        against its confinement at no cost (:func:`jaxgrow.onset.branch_distance`)."""
        n = self.n_tube_nodes
        return (np.arange(n), np.arange(n, self.mesh.n_nodes))

    @property
    def initial_gap(self) -> float:
        """δ/h = (Rc − B)/(B − A) of the reference configuration."""
        return (self.confinement_radius - 1.0) / (1.0 - self.mesh.ab)

    def _material_layers(self, mesh, confinement, layers):
        return confinement.material_layers(mesh.ab, layers, self.confinement_radius)

    def confinement_gaps(self, y, params=None) -> np.ndarray:
        """(n_θ,) distance (units of B) of each node of the tube's outer surface from the
        confinement's deformed inner surface (the polygon of its nodes)."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        p = x[ring_nodes(self.mesh, self.tube_ring)]
        a = x[ring_nodes(self.mesh, self.confinement_ring)]
        e = np.roll(a, -1, axis=0) - a
        t = np.clip(np.einsum("mnk,nk->mn", p[:, None] - a[None], e) / np.sum(e * e, 1), 0, 1)
        d = p[:, None] - (a[None] + t[..., None] * e[None])
        return np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))

    def contact_record(self, y, contact, params=None) -> dict:
        """:meth:`ContactTube.contact_record`, its ``max_wall_gap`` measured from the
        confinement's inner surface (:meth:`confinement_gaps`)."""
        rec = super().contact_record(y, contact, params)
        rec["max_wall_gap"] = float(np.max(self.confinement_gaps(y, params)))
        return rec

    def events(self, path, detach_threshold: float = DETACH_THRESHOLD,
               closure_fraction: float = 0.01, crease_angle_deg: float = 90.0):
        """:func:`jaxgrow.tube.events.path_events`, detachment from the confinement."""
        return path_events(path.g, path.extra, self.mesh.ab, detach_threshold,
                           closure_fraction, crease_angle_deg,
                           g_contact=float(theory.g_contact(self.mesh.ab, self.initial_gap)))

    def inner_radius_closed_form(self, g: float) -> float:
        """a/B of the closed-form axisymmetric state in the confinement Rc ≤ R ≤ D
        (:func:`jaxgrow.theory.layered_state` with this mesh's gap)."""
        return float(theory.layered_state(g, self.mesh.ab, self.tube_layers, self.initial_gap,
                                          self.confinement.mu, self.confinement.outer).a)
