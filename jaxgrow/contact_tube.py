"""The confined tube with self-contact of its boundary (creases, folds, lumen closure).

:class:`ContactTube` adds to :class:`~jaxgrow.model.ConfinedTube` an IPC point–edge barrier
between every boundary node and every boundary edge it is not an endpoint of (inner surface
on itself, outer on itself, inner on outer), see :mod:`jaxgrow.self_contact`.

Candidate pairs (fixed capacity, rebuilt outside jit, as jax-md's neighbour lists):

- At a build, at positions x_b, every (node, edge) pair closer than d̂_s + skin is listed in
  ``ContactData.pairs`` (capacity C, padded and masked); more than C raises the capacity
  (a recompile) and builds again.
- Every Newton step is capped so that no boundary node moves more than skin/2 from x_b.
  A pair left out at the build was farther than d̂_s + skin, and each of its three nodes has
  moved at most skin/2, so it is still farther than d̂_s: its barrier is exactly zero and it
  cannot have crossed. The list is therefore exact for every state the solver visits.
- When a node has used most of its budget the solve stops with NEEDS_REFRESH; the driver
  rebuilds the list around the current state and resumes.

Sparse matrix with a changing pattern but static shapes: the pair blocks couple nodes that
are far apart in the mesh, so the pattern changes with the list. KLU needs unique, sorted
coordinates, so each build computes the union pattern (outside jit) and pads it to a fixed
length with the coordinates of an identity block of m dummy unknowns appended to the
system (right-hand side 0, solution 0): the shapes never change and nothing is recompiled.
The padding's explicit zeros lie inside disjoint DUMMY_BLOCK × DUMMY_BLOCK diagonal blocks
of the dummy part (filled one block after another), so KLU's block triangular form splits
them off as small independent blocks; spread over the rows of one m×m block instead, as
before, they made KLU factorise a dense m×m matrix, ~40 % of the solve on the 128×16 mesh.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from . import self_contact as sc
from .mesh import AnnulusMesh
from .model import DEFAULT_KAPPA, DIAGONAL_SHIFT, ConfinedTube, Growth, TubeParams
from .solvers.linear import SparseMatrix
from .solvers.psd import project_psd_blocks
from .solvers.newton import NewtonOptions, NewtonProblem, NewtonStatus, newton_solve

__all__ = ["ContactData", "ContactTube", "SNAP_OPTIONS", "path_events", "phase_of",
           "lumen_angles_deg", "lumen_area"]

#: Default Newton options with self-contact. Once creases have formed, a load step moves the
#: state along very soft modes (the creases deepen and shift) and Newton converges only
#: linearly: steps of 0.005-0.01 in g take 150-650 iterations on the default 128×16 mesh.
#: With a cap of 300 half of those steps failed and were cut back, and a cut step needs as
#: many iterations again (A/B = 0.6 to g = 1.24: 15 failed attempts, 173 of 338 s of Newton);
#: with 1 000 none failed (146 s). A step that cannot progress fails fast anyway (line search,
#: divergence); a snap costs its few failed attempts before the relaxation takes over.
SNAP_OPTIONS = NewtonOptions(max_iterations=1000)
#: iteration cap of the retries of a load step that ran out of its whole budget: the step is
#: halved until the relaxation takes over (``snap_dg``), and at a snap every halved attempt
#: fails too (A/B = 0.9 at g ≈ 1.98: four attempts of ~1 000 iterations, 40 s each, before
#: the relaxation); a retry that reaches the branch again converges well within this
RETRY_ITERATIONS = 300
#: iteration cap of the plain Newton solves with which :meth:`ContactTube.relax` tests whether
#: it has reached an equilibrium (every fourth outer iteration): a probe, not a solve
PROBE_ITERATIONS = 40
#: Most candidate-list rebuilds along one predictor step (see ``_predictor_max_step``).
PREDICTOR_CHUNKS = 16
#: relative residual to which :meth:`ContactTube.relax` solves its proximal subproblems (an
#: inexact proximal-point method: every accepted iterate lowers E anyway, and only the plain
#: probe solve, at the tube's own rtol, decides convergence). Solving them to 1e-9 instead
#: stalls in the flat valleys after a snap: subproblems stop near 1e-7 after 300 full Newton
#: steps, count as unfinished, and the proximal weight doubles, which slows the descent further
PROX_RTOL = 1e-6
#: scaled residual above which :meth:`ContactTube.relax`'s subproblems take the PSD-projected
#: Hessian first (``NewtonOptions.psd_rtol``). While a snap travels, the exact Hessian is
#: indefinite and its Newton steps, though downhill, are cut to α ~ 1e-3 by the line search
#: and the wall bound; the projected ones are taken at α ~ 0.2-0.9 (a trace of the thin
#: tube's snap). Below it (near an equilibrium) the exact Hessian restores quadratic
#: convergence.
PROX_PSD_RTOL = 1.0
#: size of the diagonal blocks of the dummy unknowns that hold the padding's explicit zeros
DUMMY_BLOCK = 16


@jax.tree_util.register_dataclass
@dataclasses.dataclass(frozen=True)
class ContactData:
    """Candidate pairs and the matching sparse pattern (a pytree of arrays).

    Attributes:
        pairs: (C, 3) int32 [point, edge start, edge end]; mask: (C,) bool (valid slots).
        x_build: (n_b, 2) boundary node positions at the build.
        rows, cols: (nnz_cap,) int32 sorted unique coordinates (real dofs, then dummies).
        fe_map: (E, 6, 6), wall_map: (n_out, 2, 2), pair_map: (C, 6, 6) int32 positions.
        diag: (n_dofs,) positions of the real diagonal; dummy_diag: (m,) of the dummies.
    """

    pairs: jax.Array
    mask: jax.Array
    x_build: jax.Array
    rows: jax.Array
    cols: jax.Array
    fe_map: jax.Array
    wall_map: jax.Array
    pair_map: jax.Array
    diag: jax.Array
    dummy_diag: jax.Array


class ContactTube(ConfinedTube):
    """Confined tube with self-contact. Extra arguments:

    Args:
        contact_dhat_rel, contact_stiffness_rel: point–edge barrier scaling relative to the
            boundary edge length ℓ_b and μ (see :func:`jaxgrow.self_contact.pair_barrier_parameters`).
        skin_rel: candidate-list skin as a multiple of ℓ_b.
        capacity: initial number of candidate slots (grows automatically).
        snap_dg: a growth step no larger than this that Newton cannot solve is handed to
            :meth:`relax` (proximal-point relaxation at fixed g) before it is cut; 0: never.
        relax_on_budget: a load step whose first attempt runs through its whole Newton
            budget (``options.max_iterations``) without converging is handed to
            :meth:`relax` at once (from the step's start point, at the step's g), whatever
            its size (needs ``snap_dg`` > 0); False: only steps no larger than ``snap_dg``
            are, after the step has been halved down to them.
    """

    def __init__(self, mesh: AnnulusMesh, gap: float = 0.0, kappa: float = DEFAULT_KAPPA,
                 mu: float = 1.0, contact_dhat_rel: float = 1e-2,
                 contact_stiffness_rel: float = 0.1, skin_rel: float = 1.0,
                 capacity: int | None = None, options: NewtonOptions = SNAP_OPTIONS,
                 snap_dg: float = 1e-3, relax_on_budget: bool = True, **kwargs):
        super().__init__(mesh, gap=gap, kappa=kappa, mu=mu, options=options, **kwargs)
        self.snap_dg = float(snap_dg)
        self.relax_on_budget = bool(relax_on_budget)
        self._predictor_bounds = jax.jit(self._predictor_bounds_impl)
        self.relax_progress = None  # a callable receiving one line per relaxation iteration
        self._g_accepted = None
        self._ran_out = False  # a load step since the last accepted state used all its budget
        self.boundary_nodes = np.concatenate([mesh.inner_nodes, mesh.outer_nodes]).astype(np.int64)
        self.boundary_edges = np.concatenate([mesh.inner_edges, mesh.outer_edges]).astype(np.int64)
        xb = mesh.nodes[self.boundary_edges]
        self.edge_length = float(np.min(np.linalg.norm(xb[:, 1] - xb[:, 0], axis=1)))
        self.contact_dhat, self.contact_stiffness = sc.pair_barrier_parameters(
            mu, self.edge_length, contact_dhat_rel, contact_stiffness_rel)
        self.skin = skin_rel * self.edge_length
        self._is_inner = np.zeros(mesh.n_nodes, bool)
        self._is_inner[mesh.inner_nodes] = True
        self._bn = jnp.asarray(self.boundary_nodes, jnp.int32)
        # each pair is weighted by its point's reference boundary length (a traction-like
        # barrier, as for the wall): half the two adjacent boundary edges
        w = np.zeros(mesh.n_nodes)
        lengths = np.linalg.norm(xb[:, 1] - xb[:, 0], axis=1)
        np.add.at(w, self.boundary_edges[:, 0], 0.5 * lengths)
        np.add.at(w, self.boundary_edges[:, 1], 0.5 * lengths)
        self._node_weight = jnp.asarray(w)
        self._inner_loop = mesh.inner_loop()  # (node, previous, next), counter-clockwise
        n_b = self.boundary_nodes.size
        self._set_capacity(capacity or 8 * n_b)

    # ------------------------------------------------------------------ pattern machinery
    def _set_capacity(self, capacity: int):
        self.capacity = int(capacity)
        # at most 36·C + m padding entries (when every pair entry falls on an FE entry): the
        # m/s dummy blocks of size s hold m·s ≥ 36·C + m of them
        s = DUMMY_BLOCK
        self.n_dummy = s * max(1, math.ceil(36 * self.capacity / (s * (s - 1))))
        self.nnz_cap = self.pattern.nnz + 36 * self.capacity + self.n_dummy
        m = self.n_dummy
        bi, bj = np.meshgrid(np.arange(s), np.arange(s), indexing="ij")
        off = (bi != bj).ravel()
        base = (np.arange(0, m, s)[:, None] * (m + 1)).astype(np.int64)  # block corners, flat m×m
        # off-diagonal slots, block after block (flat m×m indices)
        self._dummy_off = (base + (bi.ravel() * m + bj.ravel())[off][None, :]).ravel()
        self.contact_problem = self._contact_problem()
        self._ctangent = jax.jit(self._ctangent_impl)
        self.prox_problem = self._prox_problem()
        # ONE compiled program for every contact solve (plain, probe, proximal): the plain
        # solves are proximal ones with c = 0 (which adds exact zeros to E, ∇E and H), and the
        # options are arguments (a pytree of traced scalars), not constants. Three programs
        # took ~11 s each to compile on a 2-core CPU for a 32×4 mesh.
        self._solve_prox = jax.jit(self._solve_prox_impl)

    def build_contact(self, y, params: TubeParams | None = None) -> ContactData:
        """Candidate pairs around the state y and their sparse pattern (NumPy, outside jit)."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        while True:
            pairs, mask, n_found, overflow = sc.candidate_pairs(
                x, self.boundary_nodes, self.boundary_edges, self.contact_dhat + self.skin,
                self.capacity)
            if not overflow:
                break
            self._set_capacity(2 * max(self.capacity, n_found))
        n, m = self.mesh.n_dofs, self.n_dummy
        width = n + m
        pairs = np.asarray(pairs, np.int64)
        dofs = (2 * pairs[:, :, None] + np.arange(2)).reshape(-1, 6)
        pair_keys = (dofs[:, :, None] * width + dofs[:, None, :]).reshape(-1)
        fe_keys = self.pattern.rows.astype(np.int64) * width + self.pattern.cols
        union = np.unique(np.concatenate([fe_keys, pair_keys]))
        n_pad = self.nnz_cap - union.size
        # dummy coordinates: all m diagonals, then off-diagonals of the first dummy blocks
        dummy = np.concatenate([np.arange(m, dtype=np.int64) * (m + 1),
                                self._dummy_off[: n_pad - m]])
        if dummy.size != n_pad:
            raise AssertionError("internal error: dummy block too small for the padding")
        dummy = np.sort(dummy)
        d_rows, d_cols = n + dummy // m, n + dummy % m
        keys = np.concatenate([union, d_rows * width + d_cols])
        pos = lambda k: np.searchsorted(keys, k).astype(np.int32)  # noqa: E731
        fe_pos = pos(fe_keys)
        fe_map = fe_pos[self.pattern.block_maps[0]]
        wall_map = fe_pos[self.pattern.block_maps[1]]
        pair_map = pos(pair_keys).reshape(-1, 6, 6)
        diag = fe_pos[self.pattern.diag]
        dummy_diag = pos((n + np.arange(m)) * width + n + np.arange(m))
        xb = x[self.boundary_nodes]
        return ContactData(
            pairs=jnp.asarray(pairs, jnp.int32), mask=jnp.asarray(mask, bool),
            x_build=jnp.asarray(xb), rows=jnp.asarray(keys // width, jnp.int32),
            cols=jnp.asarray(keys % width, jnp.int32), fe_map=jnp.asarray(fe_map),
            wall_map=jnp.asarray(wall_map), pair_map=jnp.asarray(pair_map),
            diag=jnp.asarray(diag), dummy_diag=jnp.asarray(dummy_diag))

    # ------------------------------------------------------------------ energy and derivatives
    def contact_energy(self, y, params: TubeParams, growth: Growth, contact: ContactData):
        x = params.X + y.reshape(-1, 2)
        xp = x[contact.pairs]
        e = jax.vmap(sc.pair_barrier, in_axes=(0, 0, 0, None, None))(
            xp[:, 0], xp[:, 1], xp[:, 2], self.contact_dhat, self.contact_stiffness)
        e = self._node_weight[contact.pairs[:, 0]] * e
        return self.energy(y, params, growth) + jnp.sum(jnp.where(contact.mask, e, 0.0))

    def _blocks(self, y, params, growth, contact):
        x = params.X + y.reshape(-1, 2)
        h_el, h_wall = self.hessian_blocks(y, params, growth)

        def pair(x6, w):
            x3 = x6.reshape(3, 2)
            return w * sc.pair_barrier(x3[0], x3[1], x3[2], self.contact_dhat, self.contact_stiffness)

        h_pair = jax.vmap(jax.hessian(pair))(x[contact.pairs].reshape(-1, 6),
                                             self._node_weight[contact.pairs[:, 0]])
        h_pair = jnp.where(contact.mask[:, None, None], h_pair, 0.0)
        return h_el, h_wall, h_pair

    def _assemble(self, blocks, params, contact):
        h_el, h_wall, h_pair = blocks
        vals = jax.ops.segment_sum(
            jnp.concatenate([h_el.ravel(), h_wall.ravel(), h_pair.ravel()]),
            jnp.concatenate([contact.fe_map.ravel(), contact.wall_map.ravel(),
                             contact.pair_map.ravel()]),
            self.nnz_cap)
        vals = vals.at[contact.diag].add(DIAGONAL_SHIFT * params.kappa)
        vals = vals.at[contact.dummy_diag].set(1.0)
        return SparseMatrix(contact.rows, contact.cols, vals)

    def contact_hessian(self, y, params, growth, contact) -> SparseMatrix:
        """Sparse Hessian on n_dofs + m unknowns (the m dummies form an identity block)."""
        return self._assemble(self._blocks(y, params, growth, contact), params, contact)

    def contact_hessian_psd(self, y, params, growth, contact) -> SparseMatrix:
        """The same with every element, wall and pair block projected onto PSD matrices."""
        return self._assemble(project_psd_blocks(*self._blocks(y, params, growth, contact)),
                              params, contact)

    def _linear_solve(self, H, rhs):
        full = jnp.concatenate([rhs, jnp.zeros((self.n_dummy,) + rhs.shape[1:], rhs.dtype)])
        return self._sparse_solve(H, full)[: rhs.shape[0]]

    def _skin_max_step(self, y, p, params, contact):
        """Largest α keeping every boundary node within skin/2 of its position at the build."""
        x = (params.X + y.reshape(-1, 2))[self._bn]
        return sc.skin_max_step(x, p.reshape(-1, 2)[self._bn], contact.x_build, 0.5 * self.skin)

    def contact_max_step(self, y, p, params, contact, polar: bool = False):
        """Step bound along p: wall and inversion (along :meth:`retract`'s path when
        ``polar``, else the straight step), point–edge CCD and the candidate skin."""
        x = params.X + y.reshape(-1, 2)
        a_pairs = sc.max_step_pairs(x, p.reshape(-1, 2), contact.pairs, contact.mask)
        a_tube = self.newton_max_step(y, p, params) if polar else self.max_step(y, p, params)
        return jnp.minimum(jnp.minimum(a_tube, a_pairs), self._skin_max_step(y, p, params, contact))

    def segment_ok(self, y, y_new, params, contact):
        """True when the straight motion from y to y_new crosses no candidate pair (CCD with
        the usual margin) and stays within the skin: the check a curved line-search path
        (:meth:`retract`) needs, as its bounds were computed along the straight step."""
        dx = (y_new - y).reshape(-1, 2)
        x = params.X + y.reshape(-1, 2)
        a_pairs = sc.max_step_pairs(x, dx, contact.pairs, contact.mask)
        return (a_pairs >= 1.0) & (self._skin_max_step(y, y_new - y, params, contact) >= 1.0)

    def _needs_refresh(self, y, params, contact):
        x = (params.X + y.reshape(-1, 2))[self._bn]
        return jnp.max(jnp.linalg.norm(x - contact.x_build, axis=1)) > 0.4 * self.skin

    def _contact_problem(self) -> NewtonProblem:
        return NewtonProblem(
            value=lambda y, a: self.contact_energy(y, *a),
            value_and_grad=lambda y, a: jax.value_and_grad(self.contact_energy)(y, *a),
            hessian=lambda y, a: self.contact_hessian(y, *a),
            hessian_psd=lambda y, a: self.contact_hessian_psd(y, *a),
            linear_solve=self._linear_solve,
            residual_scale=lambda a: a[0].force_scale,
            max_step=lambda y, p, a: self.contact_max_step(y, p, a[0], a[2], polar=True),
            project=lambda y, p, a: self._project_rotation(y, p, a[0]),
            refresh=lambda y, a: self._needs_refresh(y, a[0], a[2]),
            retract=lambda y, p, alpha, a: self.retract(y, p, alpha, a[0]),
            segment_ok=lambda y, y_new, a: self.segment_ok(y, y_new, a[0], a[2]),
        )

    # ------------------------------------------------------------------ proximal relaxation
    @staticmethod
    def _prox_energy(e, y, prox):
        c, y_ref = prox
        return e + 0.5 * c * jnp.sum((y - y_ref) ** 2)

    @staticmethod
    def _prox_shift(H, contact, prox):
        return SparseMatrix(H.rows, H.cols, H.values.at[contact.diag].add(prox[0]))

    def _prox_problem(self) -> NewtonProblem:
        def value(y, a):
            return self._prox_energy(self.contact_energy(y, *a[:3]), y, a[3])

        # args are (params, growth, contact, prox): the step bound, projection, refresh test
        # and linear solve of the contact problem apply unchanged
        return self.contact_problem._replace(
            value=value,
            value_and_grad=jax.value_and_grad(value),
            hessian=lambda y, a: self._prox_shift(self.contact_hessian(y, *a[:3]), a[2], a[3]),
            hessian_psd=lambda y, a: self._prox_shift(self.contact_hessian_psd(y, *a[:3]), a[2],
                                                      a[3]),
        )

    def _solve_prox_impl(self, y0, params, growth, contact, prox, options):
        return newton_solve(self.prox_problem, y0, (params, growth, contact, prox), options)

    def _psolve(self, y0, params, growth, contact, prox):
        opts = self.options._replace(rtol=max(self.options.rtol, PROX_RTOL),
                                     psd_rtol=min(self.options.psd_rtol, PROX_PSD_RTOL))
        prox = tuple(jnp.asarray(v, jnp.float64) for v in prox)
        return self._solve_prox(y0, params, growth, contact, prox, opts)

    def _csolve(self, y0, params, growth, contact, options=None):
        zero = (jnp.zeros((), jnp.float64), jnp.zeros_like(y0))
        return self._solve_prox(y0, params, growth, contact, zero,
                                self.options if options is None else options)

    def relax(self, y0, params=None, g=None, c0_rel=1e-3, max_outer=1000, max_iterations=30000,
              progress=None):
        """Proximal-point relaxation at fixed g, for snaps (a crease nucleating, a lobe detaching).

        Each outer iteration minimises E(y) + (c/2)|y − y_k|² by Newton from y_k (the
        proximal term adds c to the Hessian's diagonal, so the subproblem is well conditioned
        and its minimiser lies close to y_k even where E has no nearby minimum); E decreases
        monotonically along the y_k. c starts at ``c0_rel`` times the median Hessian diagonal,
        is divided by 4 after an easy subproblem (≤ 8 iterations) and doubled after an
        unfinished one (whose progress is kept: every accepted iterate lowers E). Every
        fourth outer iteration, and once c is negligible, a plain Newton solve from y_k is
        tried (at most PROBE_ITERATIONS iterations: a probe, so that a long snap does not
        spend its budget on it), unless the last subproblem stopped at NEEDS_REFRESH: its
        iterates then moved a boundary node by 0.4 skin, so y_k is still travelling and a
        probe would be spent in vain (while a lobe slides, that was ~90 probes and a quarter
        of the relaxation's time). The relaxation stops when a probe converges (y_k is near
        an equilibrium of E), or gives up when two outer iterations in a row do not move
        (iterates jammed against a barrier). Returns (state, contact, n_outer, total Newton
        iterations); check ``state.status``."""
        params = self.params if params is None else params
        growth = self.growth(g)
        y = jnp.asarray(y0, jnp.float64)
        contact = self.build_contact(y, params)
        # eager on purpose (it compiles op by op, ~15 s on a 2-core CPU the first time): the
        # jitted Hessian differs from it in the last bits, and a snap's path follows c's bits
        H = self.contact_hessian(y, params, growth, contact)
        # the median, not the mean: a node jammed against a barrier (as a failed attempt at a
        # snap can leave one) has a diagonal ~1/d², which made the mean ~1e16 and c so large
        # that the iterates could not move (the relaxation stalled and gave up)
        c_scale = float(jnp.median(H.values[contact.diag]))
        c = c0_rel * c_scale
        total, stalled, travelling = 0, 0, False
        for k in range(max_outer):
            contact = self.build_contact(y, params)
            # near an equilibrium of E already? (not while the iterates still travel)
            if (c < 1e-9 * c_scale or k % 4 == 3) and not travelling:
                # the probe's candidate list is built around ITS last iterate, not around y:
                # keep it out of ``contact``, which the proximal solve below starts from y with
                state, probe_contact, _ = self.solve_contact(y, params, growth, probe=True)
                total += int(state.iteration)
                if int(state.status) == NewtonStatus.CONVERGED:
                    return state, probe_contact, k, total
            st = self._psolve(y, params, growth, contact, (jnp.asarray(c), y))
            it = int(st.iteration)
            total += it
            travelling = int(st.status) == NewtonStatus.NEEDS_REFRESH
            moved = float(jnp.linalg.norm(st.y - y))
            if progress is not None:
                progress(f"relax g={g:.5f} outer={k} c={c:.3e} newton={it} "
                         f"status={NewtonStatus(int(st.status)).name} energy={float(st.f):.10e} "
                         f"|y-y_k|={moved:.2e}")
            # every accepted Newton iterate lowers E + (c/2)|y − y_k|², hence E: keep the
            # progress of an unfinished subproblem too, and only stiffen the proximal term
            if int(st.status) != NewtonStatus.NONFINITE and bool(jnp.isfinite(st.f)):
                y = st.y
            stalled = stalled + 1 if moved <= 1e-10 * (float(jnp.linalg.norm(y)) + 1.0) else 0
            if stalled >= 2:  # jammed against a barrier: more iterations will not help
                break
            if int(st.status) == NewtonStatus.CONVERGED and it <= 8:
                c *= 0.25
            elif int(st.status) not in (NewtonStatus.CONVERGED, NewtonStatus.NEEDS_REFRESH):
                c *= 2.0
            if total > max_iterations:
                break
        state, contact, _ = self.solve_contact(y, params, growth)
        return state, contact, max_outer, total + int(state.iteration)

    def solve_contact(self, y0, params=None, growth=None, g=None, max_refresh=500,
                      probe: bool = False, max_iterations: int | None = None):
        """Newton solve with candidate rebuilds; returns (state, contact data, n_rebuilds).

        ``max_iterations`` (default ``options.max_iterations``) bounds the iterations of the
        whole solve, all rebuilds together (each resumed solve gets what is left of it);
        ``probe``: at most PROBE_ITERATIONS (a quick test whether y0 lies near an
        equilibrium)."""
        cap = PROBE_ITERATIONS if probe else (
            self.options.max_iterations if max_iterations is None else int(max_iterations))
        params = self.params if params is None else params
        growth = self.growth(g) if growth is None else growth
        y = jnp.asarray(y0, jnp.float64)
        total_it = 0
        for k in range(max_refresh):
            contact = self.build_contact(y, params)
            # the budget left is an argument of the one compiled program, not a constant
            state = self._csolve(y, params, growth, contact,
                                 self.options._replace(max_iterations=cap - total_it))
            total_it += int(state.iteration)
            if int(state.status) != NewtonStatus.NEEDS_REFRESH:
                return state._replace(iteration=jnp.asarray(total_it)), contact, k
            if total_it >= cap:  # the budget is for the whole solve
                status = jnp.asarray(NewtonStatus.MAX_ITERATIONS, jnp.int32)
                return state._replace(iteration=jnp.asarray(total_it), status=status), contact, k
            y = state.y
        return state._replace(iteration=jnp.asarray(total_it)), contact, max_refresh

    # ------------------------------------------------------------------ arc-length hooks
    def continuation_problem(self):
        """As :meth:`ConfinedTube.continuation_problem` with self-contact; args = (params,
        contact). Steps are capped by the wall, inversion, point–edge CCD and skin bounds;
        the corrector asks for a candidate rebuild like Newton does."""
        def growth_args(g, a):
            return a[0], self.growth(g), a[1]

        return super().continuation_problem()._replace(
            residual=lambda y, g, a: jax.grad(self.contact_energy)(y, *growth_args(g, a)),
            jacobian=lambda y, g, a: self.contact_hessian(y, *growth_args(g, a)),
            linear_solve=self._linear_solve,
            max_step=lambda y, p, a: self.contact_max_step(y, p, a[0], a[1]),
            refresh=lambda y, a: self._needs_refresh(y, a[0], a[1]),
        )

    def _continuation_args(self, y, params):
        return (params, self.build_contact(y, params))

    def _refresh_continuation_args(self, y, args):
        return (args[0], self.build_contact(y, args[0]))

    def _stability_operators(self, y, params, g, args):
        # the dummy unknowns form a decoupled identity block: the analysis pads and restricts
        H = self.contact_hessian(y, params, self.growth(g), args[1])
        return H, y.shape[0] + self.n_dummy

    def _continuation_extra(self, args):
        return {"contact": args[1], "rebuilds": 0}

    # ------------------------------------------------------------------ events
    def pair_distances(self, y, contact: ContactData, params=None):
        """(C,) point–edge distances of the listed pairs (NaN for masked slots)."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        pr = np.asarray(contact.pairs)
        d2 = _pair_distance_sq(jnp.asarray(x[pr[:, 0]]), jnp.asarray(x[pr[:, 1]]),
                               jnp.asarray(x[pr[:, 2]]))
        return np.where(np.asarray(contact.mask), np.sqrt(np.asarray(d2)), np.nan)

    # ------------------------------------------------------------------ growth-path hooks
    def _step_solve(self, y0, params, g):
        retry = self._ran_out
        cap = min(RETRY_ITERATIONS, self.options.max_iterations) if retry else None
        state, contact, rebuilds = self.solve_contact(y0, params, g=g, max_iterations=cap)
        ran_out = int(state.status) == NewtonStatus.MAX_ITERATIONS
        self._ran_out |= ran_out
        relaxed = 0
        g_last = getattr(self, "_g_accepted", None)
        stepped = g_last is not None and g > g_last
        # a whole budget of descent iterations without converging: the branch has most likely
        # ended (a snap); relax at once instead of halving the step down to snap_dg, which at
        # a snap only repeats failing attempts (see RETRY_ITERATIONS)
        on_budget = ran_out and not retry and self.relax_on_budget
        # or a small step that still fails: the branch has ended
        small = (int(state.status) != NewtonStatus.CONVERGED and stepped
                 and g - g_last <= self.snap_dg)
        if self.snap_dg > 0 and stepped and (on_budget or small):
            # relax at this g from the step's start point. Not from where the attempt stopped:
            # at a snap its last iterates pile up against a barrier, and the relaxation cannot
            # move from there. A run-out attempt's iterations count with the relaxation's
            spent = int(state.iteration) if on_budget else 0
            state, contact, relaxed, total = self.relax(y0, params, g=g,
                                                        progress=self.relax_progress)
            state = state._replace(iteration=jnp.asarray(spent + total))
        return state, {"contact": contact, "rebuilds": rebuilds, "relaxed": relaxed}

    def _ctangent_impl(self, y, params, g, contact):
        # the pair barrier does not depend on g: ∂²E/∂y∂g is that of the tube energy
        dgrad = self.growth_rate_of_gradient(y, params, g)
        H = self.contact_hessian(y, params, self.growth(g), contact)
        return self._project_rotation(y, self._linear_solve(H, -dgrad), params)

    def _step_tangent(self, y, params, g, extra):
        contact = self.build_contact(y, params) if extra is None else extra["contact"]
        return self._ctangent(jnp.asarray(y, jnp.float64), params, jnp.asarray(g, jnp.float64),
                              contact)

    def _predictor_bounds_impl(self, y, dy, params, contact):
        x = params.X + y.reshape(-1, 2)
        a_pairs = sc.max_step_pairs(x, dy.reshape(-1, 2), contact.pairs, contact.mask)
        return (jnp.minimum(self.max_step(y, dy, params), a_pairs),
                self._skin_max_step(y, dy, params, contact))

    def _predictor_max_step(self, y, dy, params):
        """Bound A on the predictor y + a·dy: the straight path a ∈ [0, A) crosses nothing.

        The path is walked in chunks: a candidate list is built at the chunk's start, the
        chunk ends where a boundary node leaves the skin/2 neighbourhood of that build (up to
        there every pair not in the list stays farther than d̂ apart), and within it the
        point–edge CCD of the listed pairs, the wall and the inversion bounds apply. Bounding
        the whole predictor by the first list's skin instead (as Newton's steps are) shrank
        it whenever the surface moved more than skin/2 = half an inner edge per load step,
        i.e. on every fine mesh, and the shrunk predictor undid the interior's relaxation:
        a 256×16 mesh took ~200 Newton iterations per smooth load step instead of 4.
        Returns +inf once the path to a = 1 is covered; at most PREDICTOR_CHUNKS lists."""
        y = jnp.asarray(y, jnp.float64)
        dy = jnp.asarray(dy, jnp.float64)
        done = 0.0
        for _ in range(PREDICTOR_CHUNKS):
            y_a = y + done * dy
            contact = self.build_contact(y_a, params)
            a_other, a_skin = (float(v) for v in self._predictor_bounds(y_a, dy, params, contact))
            if a_other <= a_skin:
                return done + a_other
            done += a_skin
            if done >= 1.0:
                return math.inf
        return done

    def _step_record(self, y, params, g, extra) -> dict:
        self._g_accepted = float(g)
        self._ran_out = False
        contact = extra["contact"]
        d = self.pair_distances(y, contact, params)
        pr = np.asarray(contact.pairs)
        inner_pt = self._is_inner[pr[:, 0]]
        inner_edge = self._is_inner[pr[:, 1]] & self._is_inner[pr[:, 2]]
        active = np.nan_to_num(d, nan=np.inf) < self.contact_dhat
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        area = float(lumen_area(x, self._inner_loop))
        gap = float(params.wall_radius) - np.linalg.norm(x[self.mesh.outer_nodes], axis=1)
        return {
            "active_inner_contacts": int(np.sum(active & inner_pt & inner_edge)),
            "active_outer_contacts": int(np.sum(active & ~inner_pt & ~inner_edge)),
            "active_inner_outer_contacts": int(np.sum(active & (inner_pt != inner_edge))),
            "min_contact_distance": float(np.nanmin(d)) if np.any(np.isfinite(d)) else None,
            "max_wall_gap": float(np.max(gap)),
            "lumen_area": float(area),
            "min_groove_angle_deg": float(np.min(self.groove_angles(y, params))),
            "candidate_rebuilds": int(extra["rebuilds"]),
            "relaxation_steps": int(extra.get("relaxed", 0)),
        }

    def groove_angles(self, y, params=None):
        """(n_inner,) opening angle of the lumen at each inner-surface node, in degrees.

        The angle between the two boundary edges at the node, measured on the lumen side
        (about 180° − 360°/n on the reference circle). A crease is a groove of the surface into
        the solid, so at its tip the lumen angle falls toward 0 as its flanks fold shut."""
        params = self.params if params is None else params
        x = np.asarray(params.X) + np.asarray(y).reshape(-1, 2)
        return np.asarray(lumen_angles_deg(x, self._inner_loop))

    def _progress_suffix(self, path) -> str:
        e = path.extra
        return (f"  contacts in/out={e['active_inner_contacts'][-1]}/{e['active_outer_contacts'][-1]}"
                f"  wall gap={e['max_wall_gap'][-1]:.2e}  fold={e['min_groove_angle_deg'][-1]:.0f}°")

    def events(self, path, detach_threshold: float = 0.01, closure_fraction: float = 0.01,
               crease_angle_deg: float = 90.0):
        """Events of a growth path (g of first occurrence, or None) and the phase: see
        :func:`path_events` (this tube's A/B; the records ``_step_record`` makes)."""
        from . import theory

        return path_events(path.g, path.extra, self.mesh.ab, detach_threshold,
                           closure_fraction, crease_angle_deg,
                           g_contact=float(theory.g_contact(self.mesh.ab, self.gap)))


# jitted once (run eagerly, each of its operations would compile on its own)
_pair_distance_sq = jax.jit(jax.vmap(sc.point_edge_distance_sq))


def lumen_angles_deg(x, loop):
    """(n,) lumen-side angle (degrees) at each inner-surface node: the angle between its two
    boundary edges measured on the lumen side (180° − 360°/n on the reference circle; it falls
    toward 0 at the tip of a crease). x (N, 2) positions; loop (n, 3) node, previous, next
    (:meth:`AnnulusMesh.inner_loop`). NumPy or JAX arrays (jnp, so it jits and vmaps)."""
    n, p, q = x[loop[:, 0]], x[loop[:, 1]], x[loop[:, 2]]
    a, b = p - n, q - n
    cross = b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0]
    return jnp.degrees(jnp.mod(jnp.arctan2(cross, jnp.sum(a * b, 1)), 2 * jnp.pi))


def lumen_area(x, loop):
    """Area enclosed by the inner surface (shoelace over the ordered loop of
    :meth:`AnnulusMesh.inner_loop`), units of B². x (N, 2); loop (n, 3)."""
    p, q = x[loop[:, 0]], x[loop[:, 2]]
    return 0.5 * jnp.abs(jnp.sum(p[:, 0] * q[:, 1] - q[:, 0] * p[:, 1]))


def phase_of(crease, detach) -> str:
    """The morphology from the g of the first crease and of detachment (None: not seen):
    "none", "crease", "detach", "crease-then-detach" or "detach-then-crease"."""
    if crease is None and detach is None:
        return "none"
    if detach is None:
        return "crease"
    if crease is None:
        return "detach"
    return "crease-then-detach" if crease <= detach else "detach-then-crease"


def _left_wall(max_gap, threshold):
    """Per state: off the wall (largest gap above threshold) after an earlier state on it."""
    on = max_gap <= threshold
    was_on = np.concatenate([[False], np.cumsum(on)[:-1] > 0])
    return (~on) & was_on


def path_events(g, records, ab: float, detach_threshold: float = 0.01,
                closure_fraction: float = 0.01, crease_angle_deg: float = 90.0,
                g_contact: float = 1.0):
    """Events of a growth path (g of first occurrence, or None) and its phase.

    Args:
        g: (n,) growth ratios of the accepted states, increasing.
        records: per-state lists ``min_groove_angle_deg``, ``active_inner_contacts``,
            ``max_wall_gap`` (units of B) and ``lumen_area`` (units of B²), as
            :meth:`ContactTube._step_record` makes them.
        ab: A/B of the reference tube (h = 1 − A/B, reference lumen area πA²).
        g_contact: g₀ = 1 + δ/B, the growth at which the stress-free tube reaches the wall;
            lengths are measured on the tube as it reaches the wall (thickness g₀h, lumen
            area πg₀²A²), so the events of a tube with a gap are comparable with g₀ times
            those without.

    crease: the inner surface has folded: at some node the lumen angle between its two
    edges (:meth:`ContactTube.groove_angles`) is below ``crease_angle_deg`` (90°). On the
    default mesh this angle falls from ~130° to ~45° within one step when the crease snaps
    in, so any threshold between 60° and 110° gives the same g to within that step.
    crease_contact: an inner-surface node within d̂_s of a non-adjacent inner-surface edge
    (the crease's flanks have closed onto each other; on a P1 mesh this happens later than
    the fold, as the flanks close gradually). detach: some outer node farther than
    ``detach_threshold``·g₀h from the wall after the tube has been on the wall (every outer
    node within that distance) at an earlier state, so the free growth of a tube with a gap
    is not counted. lumen_closed: lumen area below
    ``closure_fraction`` of πg₀²A². The phase (:func:`phase_of`) uses
    crease and detach.
    """
    g = np.asarray(g, float)
    h = (1.0 - ab) * g_contact

    def first(flags):
        flags = np.asarray(flags)
        return float(g[np.argmax(flags)]) if flags.any() else None

    ev = {
        "crease": first(np.asarray(records["min_groove_angle_deg"]) < crease_angle_deg),
        "crease_contact": first(np.asarray(records["active_inner_contacts"]) > 0),
        "detach": first(_left_wall(np.asarray(records["max_wall_gap"]), detach_threshold * h)),
        "lumen_closed": first(np.asarray(records["lumen_area"])
                              < closure_fraction * math.pi * (g_contact * ab)**2),
    }
    return ev, phase_of(ev["crease"], ev["detach"])
