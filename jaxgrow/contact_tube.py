"""The confined tube with self-contact of its boundary (creases, folds, lumen closure).

:class:`ContactTube` adds to :class:`~jaxgrow.model.ConfinedTube` an IPC point–edge barrier
between every boundary node and every boundary edge it is not an endpoint of (inner surface
on itself, outer on itself, inner on outer), see :mod:`jaxgrow.self_contact`. It is a facade:
the candidate lists and their padded sparse pattern are :mod:`jaxgrow.tube.contact`, the
events :mod:`jaxgrow.tube.events`, the load-step rule :class:`~jaxgrow.drivers.strategy.
ContactSteps`, and the rebuild loop and the snap relaxation :mod:`jaxgrow.drivers.relax`.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import self_contact as sc
from . import theory
from .drivers import relax as _relax
from .drivers.relax import RelaxOptions
from .drivers.strategy import ContactSteps, RateOptions, SnapOptions
from .mesh import AnnulusMesh
from .model import ConfinedTube
from .solvers.linear import SparseMatrix
from .solvers.newton import NewtonOptions, newton_solve
from .solvers.psd import project_psd_blocks
from .tube import contact as tc
from .tube import feasibility as tf
from .tube.contact import ContactData, ContactOptions
from .tube.events import (DETACH_THRESHOLD, contact_record, lumen_angles_deg, lumen_area,
                          path_events, phase_of)
from .tube.params import DEFAULT_KAPPA, Growth, PairParams, TubeParams

__all__ = ["ContactData", "ContactSystem", "ContactTube", "SNAP_OPTIONS", "path_events", "phase_of",
           "lumen_angles_deg", "lumen_area"]

#: Newton options with self-contact: once creases have formed a load step converges only
#: linearly along very soft modes, and a tight cap cuts back steps that would have converged.
SNAP_OPTIONS = NewtonOptions(max_iterations=1000)
#: size of the diagonal blocks of the dummy unknowns (:class:`ContactOptions`)
DUMMY_BLOCK = ContactOptions().dummy_block


class ContactSystem:
    """The contact problem at fixed parameters and growth, as :mod:`jaxgrow.drivers.relax`
    sees it: candidate builds, the one compiled Newton program, the Hessian diagonal."""

    def __init__(self, tube: "ContactTube", params, growth, rate_term=None):
        self.tube, self.params, self.growth, self.options = tube, params, growth, tube.options
        n = tube.mesh.n_dofs
        #: (c, y_ref, w) of a rate-dependent step's term (c/2) Σ w (y − y_ref)², part of the
        #: step's energy (:class:`~jaxgrow.drivers.strategy.RateOptions`); none: c = 0
        self.rate_term = (jnp.zeros((), jnp.float64), jnp.zeros(n), jnp.zeros(n)) \
            if rate_term is None else tuple(jnp.asarray(v, jnp.float64) for v in rate_term)

    def build(self, y):
        return self.tube.build_contact(y, self.params)

    def newton(self, y0, contact, c, y_ref, options):
        return self.tube._solve_prox(y0, self.params, self.growth, contact, (c, y_ref),
                                     self.rate_term, options)

    def diagonal(self, y, contact):
        # eager on purpose: the jitted Hessian differs in the last bits, and a snap's path
        # follows the proximal weight's bits
        H = self.tube.contact_hessian(y, self.params, self.growth, contact)
        return H.values[contact.diag]


class ContactTube(ConfinedTube):
    """Confined tube with self-contact. Extra arguments:

    Args:
        contact_dhat_rel, contact_stiffness_rel: point–edge barrier scaling relative to the
            inner surface's shortest edge ℓ_b and μ
            (see :func:`jaxgrow.self_contact.pair_barrier_parameters`).
        skin_rel: candidate-list skin as a multiple of ℓ_b.
        capacity: initial number of candidate slots (grows automatically).
        snap_dg, relax_on_budget: when a load step is handed to :meth:`relax`
            (:class:`~jaxgrow.drivers.strategy.SnapOptions`).
        relax_options: :class:`~jaxgrow.drivers.relax.RelaxOptions`;
        contact_options: :class:`~jaxgrow.tube.contact.ContactOptions`.
        inertia_correction: True, with a solver that reveals the inertia (PARDISO, dense):
            Newton solves (H + δμM)p = −∇E with the smallest δ ≥ 0 tried that makes it
            positive definite (M: lumped nodal areas), so converged states are minima, never
            saddles; False (default): the PSD-projected Hessian where H gives no descent.
        rate, inertia: growth in time at R = τ ġ > 0 (:class:`~jaxgrow.drivers.strategy.
            RateOptions`): a snap is resolved in time, not relaxed at fixed g.
    """

    def __init__(self, mesh: AnnulusMesh, gap: float = 0.0, kappa: float = DEFAULT_KAPPA,
                 mu: float = 1.0, contact_dhat_rel: float = 1e-2,
                 contact_stiffness_rel: float = 0.1, skin_rel: float = 1.0,
                 capacity: int | None = None, options: NewtonOptions = SNAP_OPTIONS,
                 snap_dg: float = 1e-3, relax_on_budget: bool = True,
                 relax_options: RelaxOptions = RelaxOptions(),
                 contact_options: ContactOptions = ContactOptions(),
                 inertia_correction: bool = False, rate: float = 0.0, inertia: bool = False,
                 **kwargs):
        super().__init__(mesh, gap=gap, kappa=kappa, mu=mu, options=options, **kwargs)
        self.rate_options = RateOptions(rate=float(rate), inertia=bool(inertia))
        self.inertia_correction = bool(inertia_correction) and self.solver.provides_inertia
        self.snap_options = SnapOptions(float(snap_dg), bool(relax_on_budget))
        self.relax_options, self.contact_options = relax_options, contact_options
        self.boundary = tc.Boundary.of(mesh, self.contact_rings)
        self.boundary_nodes, self.boundary_edges = self.boundary.nodes, self.boundary.edges
        self.edge_length = self.boundary.edge_length
        self.contact_dhat, self.contact_stiffness = sc.pair_barrier_parameters(
            mu, self.edge_length, contact_dhat_rel, contact_stiffness_rel)
        self.skin = skin_rel * self.edge_length
        self.pair_params = PairParams(*(jnp.asarray(v, jnp.float64) for v in (
            self.boundary.node_weight, self.contact_dhat, self.contact_stiffness, self.skin)))
        self.params = dataclasses.replace(self.params, pairs=self.pair_params)
        self._predictor_bounds = jax.jit(self._predictor_bounds_impl)
        self._set_capacity(capacity or contact_options.capacity_per_node * self.boundary.nodes.size)

    snap_dg = property(lambda self: self.snap_options.snap_dg)
    contact_rings = None  # node rings in contact besides the inner surface (None: the outer)

    def _set_capacity(self, capacity: int):
        self.layout = tc.ContactLayout.of(capacity, self.pattern.nnz,
                                          self.contact_options.dummy_block)
        self.capacity, self.n_dummy, self.nnz_cap = (self.layout.capacity, self.layout.n_dummy,
                                                     self.layout.nnz_cap)
        self.contact_problem = self._contact_problem()
        self._ctangent = jax.jit(self._ctangent_impl)
        self.prox_problem = _prox_problem(self)
        # ONE compiled program for every contact solve (plain, probe, proximal, rate-dependent):
        # the plain solves are proximal ones with c = 0, and the options are traced arguments
        self._solve_prox = jax.jit(lambda y0, p, gr, contact, prox, rate, options: newton_solve(
            self.prox_problem, y0, (p, gr, contact, prox, rate), options))

    def make_params(self, mesh: AnnulusMesh | None = None, gap: float | None = None):
        """:meth:`ConfinedTube.make_params` with this tube's pair barrier (:class:`PairParams`)."""
        return dataclasses.replace(super().make_params(mesh, gap),
                                   pairs=getattr(self, "pair_params", None))

    def build_contact(self, y, params: TubeParams | None = None) -> ContactData:
        """Candidate pairs around the state y and their sparse pattern (NumPy, outside jit);
        the capacity doubles (a recompile) when the list overflows."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        while True:
            data, n_found = tc.build_contact(self.layout, self.boundary, self.pattern,
                                             self.mesh.n_dofs, x, self.contact_dhat + self.skin)
            if data is not None:
                return data
            self._set_capacity(2 * max(self.capacity, n_found))

    def contact_energy(self, y, params: TubeParams, growth: Growth, contact: ContactData):
        """E(y) of the tube plus Σ_pairs w_p κ b(d²; d̂²) (:func:`jaxgrow.tube.contact.pair_energy`)."""
        x = params.X + y.reshape(-1, 2)
        pp = _pairs(self, params)
        e = tc.pair_energy(x, contact, pp.node_weight, pp.dhat, pp.stiffness)
        return self.energy(y, params, growth) + e

    def _blocks(self, y, params, growth, contact):
        x = params.X + y.reshape(-1, 2)
        h_el, h_wall = self.hessian_blocks(y, params, growth)
        pp = _pairs(self, params)
        h_pair = tc.pair_hessian_blocks(x, contact, pp.node_weight, pp.dhat, pp.stiffness)
        return h_el, h_wall, h_pair

    def contact_hessian(self, y, params, growth, contact) -> SparseMatrix:
        """Sparse Hessian on n_dofs + m unknowns (the m dummies form an identity block)."""
        return tc.assemble_contact(self.nnz_cap, self._blocks(y, params, growth, contact),
                                   params, contact)

    def contact_hessian_psd(self, y, params, growth, contact) -> SparseMatrix:
        """The same with every element, wall and pair block projected onto PSD matrices."""
        blocks = project_psd_blocks(*self._blocks(y, params, growth, contact))
        return tc.assemble_contact(self.nnz_cap, blocks, params, contact)

    def _linear_solve(self, H, rhs):
        return _solve_real(self._sparse_solve, self.n_dummy, H, rhs)

    def contact_max_step(self, y, p, params, contact, polar: bool = False):
        """Step bound along p: wall and inversion (along :meth:`retract` if ``polar``), CCD, skin."""
        a_pairs = tc.pair_max_step(y, p, params, contact)
        a_tube = self.newton_max_step(y, p, params) if polar else self.max_step(y, p, params)
        return jnp.minimum(jnp.minimum(a_tube, a_pairs), tc.skin_max_step(
            self.boundary.bn, y, p, params, contact, _pairs(self, params).skin))

    def segment_ok(self, y, y_new, params, contact):
        """True when the straight motion y → y_new crosses no candidate pair and stays within
        the skin (the check a curved line-search path needs)."""
        a_pairs = tc.pair_max_step(y, y_new - y, params, contact)
        return (a_pairs >= 1.0) & (tc.skin_max_step(self.boundary.bn, y, y_new - y, params,
                                                    contact, _pairs(self, params).skin) >= 1.0)

    def _contact_problem(self):
        bn, frac = self.boundary.bn, self.contact_options.refresh_fraction
        return self.problem._replace(
            inertia_solve=(lambda H, rhs, d, a: _inertia_solve(self, H, rhs, d, a))
            if self.inertia_correction else None,
            value=lambda y, a: self.contact_energy(y, *a),
            value_and_grad=lambda y, a: jax.value_and_grad(self.contact_energy)(y, *a),
            hessian=lambda y, a: self.contact_hessian(y, *a),
            hessian_psd=lambda y, a: self.contact_hessian_psd(y, *a),
            linear_solve=self._linear_solve,
            max_step=lambda y, p, a: self.contact_max_step(y, p, a[0], a[2], polar=True),
            refresh=lambda y, a: tc.needs_refresh(bn, y, a[0], a[2], _pairs(self, a[0]).skin,
                                                  frac),
            retract=lambda y, p, alpha, a: self.retract(y, p, alpha, a[0]),
            clipped=False,
            segment_ok=lambda y, y_new, a: self.segment_ok(y, y_new, a[0], a[2]),
        )

    def relax(self, y0, params=None, g=None, c0_rel=None, max_outer=None, max_iterations=None,
              progress=None):
        """Proximal-point relaxation at fixed g, for snaps (:func:`jaxgrow.drivers.relax.relax`;
        keywords left at None take ``relax_options``). Returns (state, contact, n_outer,
        total Newton iterations); check ``state.status``."""
        params = self.params if params is None else params
        given = dict(c0_rel=c0_rel, max_outer=max_outer, max_iterations=max_iterations)
        opts = dataclasses.replace(self.relax_options,
                                   **{k: v for k, v in given.items() if v is not None})
        return _relax.relax(self.contact_system(params, self.growth(g)), y0, g, opts, progress)

    def solve_contact(self, y0, params=None, growth=None, g=None, max_refresh=500,
                      probe: bool = False, max_iterations: int | None = None, rate_term=None):
        """Newton solve with candidate rebuilds; returns (state, contact data, n_rebuilds).

        ``max_iterations`` (default ``options.max_iterations``): for the whole solve, all
        rebuilds together; ``probe``: ``relax_options.probe_iterations`` (is y0 near an
        equilibrium?). ``rate_term`` = (c, y_ref, w): minimise E + (c/2) Σ w (y − y_ref)²."""
        cap = self.relax_options.probe_iterations if probe else (
            self.options.max_iterations if max_iterations is None else int(max_iterations))
        params = self.params if params is None else params
        growth = self.growth(g) if growth is None else growth
        return _relax.solve_contact(self.contact_system(params, growth, rate_term=rate_term),
                                    y0, cap, max_refresh)

    def contact_system(self, params=None, growth=None, g=None,
                       rate_term=None) -> "ContactSystem":
        """The contact problem at fixed parameters and growth (+ a rate term), as
        :mod:`jaxgrow.drivers.relax` sees it."""
        params = self.params if params is None else params
        return ContactSystem(self, params, self.growth(g) if growth is None else growth,
                             rate_term)

    def steps(self, relax_progress=None) -> ContactSteps:
        """The load-step strategy (:class:`~jaxgrow.drivers.strategy.ContactSteps`)."""
        return ContactSteps(self, self.snap_options, relax_progress, self.rate_options)

    def _ctangent_impl(self, y, params, g, contact):
        # the pair barrier does not depend on g: ∂²E/∂y∂g is that of the tube energy
        dgrad = self.growth_rate_of_gradient(y, params, g)
        H = self.contact_hessian(y, params, self.growth(g), contact)
        return tf.project_rigid(y, self._linear_solve(H, -dgrad), params, self.free_body)

    def contact_tangent(self, y, g, params=None, contact=None):
        """dy/dg at a converged state with self-contact (candidates built at y if not given)."""
        params = self.params if params is None else params
        contact = self.build_contact(y, params) if contact is None else contact
        y, g = jnp.asarray(y, jnp.float64), jnp.asarray(g, jnp.float64)
        return self._ctangent(y, params, g, contact)

    def _predictor_bounds_impl(self, y, dy, params, contact):
        a_pairs = tc.pair_max_step(y, dy, params, contact)
        return (jnp.minimum(self.max_step(y, dy, params), a_pairs),
                tc.skin_max_step(self.boundary.bn, y, dy, params, contact,
                                 _pairs(self, params).skin))

    def predictor_max_step(self, y, dy, params=None) -> float:
        """Bound A on the predictor y + a·dy: the straight path a ∈ [0, A) crosses nothing
        (:func:`_predictor_max_step`)."""
        return _predictor_max_step(self, jnp.asarray(y, jnp.float64),
                                   jnp.asarray(dy, jnp.float64),
                                   self.params if params is None else params)

    def contact_record(self, y, contact: ContactData, params=None) -> dict:
        """Per-state self-contact records (:func:`jaxgrow.tube.events.contact_record`)."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        return contact_record(self.boundary, self.mesh.outer_nodes, x, params.wall_radius,
                              contact, self.contact_dhat)

    def pair_distances(self, y, contact: ContactData, params=None):
        """(C,) point–edge distances of the listed pairs (NaN for masked slots)."""
        params = self.params if params is None else params
        return tc.pair_distances(np.asarray(params.X) + np.asarray(y).reshape(-1, 2), contact)

    def groove_angles(self, y, params=None):
        """(n_inner,) opening angle of the lumen at each inner-surface node, in degrees
        (:func:`jaxgrow.tube.events.lumen_angles_deg`: it falls toward 0 at a crease tip)."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        return np.asarray(lumen_angles_deg(x, self.boundary.inner_loop))

    def events(self, path, detach_threshold: float = DETACH_THRESHOLD,
               closure_fraction: float = 0.01, crease_angle_deg: float = 90.0):
        """Events of a growth path (g of first occurrence, or None) and the phase: see
        :func:`path_events` (this tube's A/B; the records :meth:`contact_record` makes)."""
        return path_events(path.g, path.extra, self.mesh.ab, detach_threshold,
                           closure_fraction, crease_angle_deg,
                           g_contact=float(theory.g_contact(self.mesh.ab, self.gap)))

    def continuation_problem(self, on_branch: bool = False):
        """As :meth:`ConfinedTube.continuation_problem` with self-contact; args = (params,
        contact). Steps are capped by the wall, inversion, point–edge CCD and skin bounds;
        the corrector asks for a candidate rebuild like Newton does."""
        bn, frac = self.boundary.bn, self.contact_options.refresh_fraction
        on_branch_solve = self.solver.near_bifurcation().solve if on_branch else self._sparse_solve

        def growth_args(g, a):
            return a[0], self.growth(g), a[1]

        return super().continuation_problem(on_branch)._replace(
            residual=lambda y, g, a: jax.grad(self.contact_energy)(y, *growth_args(g, a)),
            jacobian=lambda y, g, a: self.contact_hessian(y, *growth_args(g, a)),
            linear_solve=(lambda H, b: _solve_real(on_branch_solve, self.n_dummy, H, b)),
            max_step=lambda y, p, a: self.contact_max_step(y, p, a[0], a[1]),
            refresh=lambda y, a: tc.needs_refresh(bn, y, a[0], a[1], _pairs(self, a[0]).skin,
                                                  frac),
        )


def _predictor_max_step(tube, y, dy, params) -> float:
    """Walked in chunks, a candidate list built at each chunk's start; a chunk ends where a
    boundary node leaves the skin/2 neighbourhood of its build, and within it the CCD, wall
    and inversion bounds apply. +inf once a = 1 is covered; at most
    ``contact_options.predictor_chunks`` lists."""
    done = 0.0
    for _ in range(tube.contact_options.predictor_chunks):
        y_a = y + done * dy
        contact = tube.build_contact(y_a, params)
        a_other, a_skin = (float(v) for v in tube._predictor_bounds(y_a, dy, params, contact))
        if a_other <= a_skin:
            return done + a_other
        done += a_skin
        if done >= 1.0:
            return math.inf
    return done


def _pairs(tube, params: TubeParams) -> PairParams:
    """The pair barrier's parameters: those ``params`` carry (as traced data), else the tube's
    own (compiled in as constants, for parameters made without them)."""
    return tube.pair_params if params.pairs is None else params.pairs


def _solve_real(solve, n_dummy, H, rhs):
    """H⁻¹ rhs on the real unknowns with ``solve`` (the dummies' zero rows appended)."""
    full = jnp.concatenate([rhs, jnp.zeros((n_dummy,) + rhs.shape[1:], rhs.dtype)])
    return solve(H, full)[: rhs.shape[0]]


def _inertia_solve(tube, H, rhs, delta, a):
    """(x, n_negative) of (H + δμM) x = rhs on the contact Hessian (dummies appended)."""
    params, contact = a[0], a[2]
    shifted = SparseMatrix(H.rows, H.cols, H.values.at[contact.diag].add(
        delta * params.mu * tube.lumped_mass(params)))
    full = jnp.concatenate([rhs, jnp.zeros((tube.n_dummy,), rhs.dtype)])
    x, n_neg, _ = tube.solver.solve_inertia(shifted, full)
    return x[: rhs.shape[0]], n_neg


def _prox_problem(tube):
    """E(y) + (c/2)|y − y_ref|² + (c_r/2) Σ w (y − y_r)², args (params, growth, contact,
    (c, y_ref), (c_r, y_r, w)): a proximal term (the snap relaxation's) and a
    rate-dependent step's term; the step bound, projection, refresh test and linear solve
    of the contact problem apply."""
    def value(y, a):
        (c, y_ref), (c_r, y_r, w) = a[3], a[4]
        return (tube.contact_energy(y, *a[:3]) + 0.5 * c * jnp.sum((y - y_ref) ** 2)
                + 0.5 * c_r * jnp.sum(w * (y - y_r) ** 2))

    def shift(H, a):
        return SparseMatrix(H.rows, H.cols,
                            H.values.at[a[2].diag].add(a[3][0] + a[4][0] * a[4][2]))

    def project(y, p, a):
        # the rate term is not rotation invariant (it holds the tube where it was), so
        # its gradient has a component along the rotation: keep it in the step there
        return jnp.where(a[4][0] > 0, p, tf.project_rigid(y, p, a[0], tube.free_body))

    return tube.contact_problem._replace(
        value=value, value_and_grad=jax.value_and_grad(value), project=project,
        hessian=lambda y, a: shift(tube.contact_hessian(y, *a[:3]), a),
        hessian_psd=lambda y, a: shift(tube.contact_hessian_psd(y, *a[:3]), a))
