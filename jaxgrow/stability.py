"""Linear wrinkling onset of the confined tube by finite elements, checked against the ODE.

:func:`fe_wrinkling` follows the axisymmetric branch of a tube on a mesh without imperfection
(Newton in g: the branch stays an equilibrium past its instability because nothing breaks
the symmetry) and watches the smallest eigenvalues of the Hessian with the outer surface held
on the wall bilaterally (:meth:`jaxgrow.model.ConfinedTube.bilateral_lowest_modes`). The onset
g_w is the first g at which one of them is negative, located by bisection between the last
stable and the first unstable state; the mode number n is the dominant circumferential
wavenumber of the crossing eigenvector. :func:`jaxgrow.wrinkling.wrinkling_onset` computes the
same quantity from the 1D incremental equations (an independent discretisation).

Which eigenvalues: the k = 8 of smallest |λ| (block inverse iteration). Just past the onset
the crossing eigenvalue is among them; far past it, more negative ones may no longer be (a
state can then look stable), which is why the scan slows down as the lowest eigenvalue
approaches zero and the bisection works inside the first bracket it finds.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from . import theory, wrinkling
from .mesh import annulus_mesh
from .model import ConfinedTube
from .solvers.newton import NewtonOptions, NewtonStatus

__all__ = ["fe_wrinkling", "stability_report"]


def _lowest(tube, y, g, k=8, free=False):
    """(λ, n): the lowest of the k eigenvalues of smallest |λ| and its mode number. With the
    outer surface on the wall it is held there bilaterally; a ``free`` body (bonded in its
    confinement, outer surface traction free) is taken as it is, and its rigid translations
    (n = 1) are left out."""
    res = (tube.lowest_modes if free else tube.bilateral_lowest_modes)(y, g, k=k)
    vals, vecs = np.asarray(res.values), np.asarray(res.vectors)
    order = np.argsort(vals) if free else [int(np.argmin(vals))]
    for j in order:
        n = tube.mode_number(vecs[:, j])
        if n >= 2 or not free:
            return float(vals[j]), n
    raise RuntimeError(f"at g={float(g):.5f} the {vals.size} eigenvalues of smallest |λ| are "
                       "all rigid translations (mode 1): ask for more")


def fe_wrinkling(ab: float, gap: float = 0.0, n_theta: int = 128, n_r: int = 16,
                 pattern: str = "alternating", kappa: float = 3e4, dg: float = 0.01,
                 dg_min: float = 1e-3, bisections: int = 10, g_start: float | None = None,
                 progress: Callable[[str], None] | None = None, layers=None,
                 volumetric: str = "element", confinement=None) -> dict:
    """FE wrinkling onset: {"g_w", "mode", "bracket", "scan", ...}.

    Scans g upward from contact. The step is dg, but never more than half the distance to
    the zero of the lowest eigenvalue extrapolated linearly from the last two states (and
    not below dg_min), so that the crossing eigenvalue is still among the few of smallest
    |λ| when it first turns negative. The first bracket (stable, unstable) is bisected
    ``bisections`` times. ``g_start``: begin the scan there (reached by a plain growth path
    without eigenvalues; it must lie before the onset) instead of just after contact.
    ``layers``: a layered tube (:class:`jaxgrow.layers.Layers`), meshed with a node ring on
    each interface. A failed axisymmetric solve is retried at steps halved toward the last
    converged g; where every retry fails past the lowest eigenvalue's extrapolated zero, that
    zero is the onset (``onset_by`` "extrapolation", else "bisection"). ``volumetric``: the
    tube's volumetric term, per triangle or per quad (:class:`jaxgrow.model.ConfinedTube`).
    ``confinement`` (:class:`jaxgrow.confinement.Confinement`): the tube bonded in it
    (:class:`jaxgrow.confinement.BondedTube` on :func:`jaxgrow.confinement.confined_mesh`,
    n_r cells through the tube): the Hessian is taken as it is (the outer surface R = D is
    free) and its rigid translations are left out."""
    t0 = time.perf_counter()
    interfaces = () if layers is None else layers.radii
    stiffest = 1.0 if layers is None else max(layers.mu) / min(layers.mu)
    options = NewtonOptions(rtol=NewtonOptions().rtol * (stiffest if stiffest > 10 else 1.0))
    if confinement is None:
        tube = ConfinedTube(annulus_mesh(ab, n_theta=n_theta, n_r=n_r, pattern=pattern,
                                         interfaces=interfaces), gap=gap, kappa=kappa,
                            layers=layers, options=options, volumetric=volumetric)
    else:
        from .confinement import BondedTube, confined_mesh

        tube = BondedTube(confined_mesh(ab, confinement, n_theta, n_r, pattern=pattern,
                                        layers=layers), confinement, layers, kappa=kappa,
                          options=options, volumetric=volumetric)
    free = confinement is not None
    g_contact, g_hi = wrinkling.g_range(ab, gap, layers, confinement)
    if layers is None and confinement is None:
        g_contact = float(theory.g_contact(ab, gap))
    g = g_contact + dg
    y = tube.initial_displacement()
    if g_start is not None and g_start > g:
        pre = tube.grow(float(g_start), dg=0.02)
        if pre.status != "converged":
            raise RuntimeError(f"growth to g_start={g_start} failed: {pre.message}")
        g, y = float(g_start), pre.u[-1].ravel()
    scan, bracket, y_prev = [], None, None
    while g < g_hi:
        st, g = _solve_or_halve(tube, y, g, scan)
        if int(st.status) != NewtonStatus.CONVERGED:
            return _extrapolated(scan, g, n_theta, n_r, pattern, tube, t0)
        y = np.asarray(st.y)
        lam, n = _lowest(tube, y, g, free=free)
        scan.append((g, lam, n))
        if progress is not None:
            progress(f"g={g:.5f}  lowest {'' if free else 'bilateral '}eigenvalue={lam:+.3e}  "
                     f"mode n={n}")
        if lam < 0:
            if len(scan) == 1:
                raise RuntimeError(f"already unstable at the first g={g:.5f}")
            bracket = [scan[-2][0], g]
            break
        y_prev = y
        step = dg
        if len(scan) >= 2:
            (g1, l1, _), (g2, l2, _) = scan[-2], scan[-1]
            slope = (l2 - l1) / (g2 - g1)
            if slope < 0:
                step = min(dg, max(dg_min, 0.5 * l2 / -slope))
        g = min(g + step, g_hi)
    if bracket is None:
        return {"g_w": None, "mode": None, "bracket": None, "scan": scan,
                "n_theta": n_theta, "n_r": n_r, "wall_time_s": time.perf_counter() - t0}
    lo, hi, y_lo = bracket[0], bracket[1], y_prev
    mode = scan[-1][2]
    for _ in range(bisections):
        mid = 0.5 * (lo + hi)
        st = tube.solve(y_lo, g=mid)
        if int(st.status) != NewtonStatus.CONVERGED:
            break
        lam, n = _lowest(tube, np.asarray(st.y), mid, free=free)
        if progress is not None:
            progress(f"  bisect g={mid:.6f}  lowest={lam:+.3e}  n={n}")
        if lam < 0:
            hi, mode = mid, n
        else:
            lo, y_lo = mid, np.asarray(st.y)
    return {"g_w": 0.5 * (lo + hi), "mode": int(mode), "bracket": [lo, hi],
            "onset_by": "bisection", "scan": scan,
            "n_theta": n_theta, "n_r": n_r, "pattern": pattern, "kappa": tube.kappa_rel,
            "wall_time_s": time.perf_counter() - t0}


#: halvings of a failed step of the FE wrinkling scan toward its last converged g
SCAN_HALVINGS = 4


def _solve_or_halve(tube, y, g, scan):
    """(state, g): the axisymmetric solve at g from y; where it fails, at g halved toward
    the scan's last converged g (up to SCAN_HALVINGS times); the last attempt's state."""
    st = tube.solve(y, g=g)
    for _ in range(SCAN_HALVINGS if scan else 0):
        if int(st.status) == NewtonStatus.CONVERGED:
            break
        g = 0.5 * (scan[-1][0] + g)
        st = tube.solve(y, g=g)
    return st, g


def _extrapolated(scan, g_fail, n_theta, n_r, pattern, tube, t0) -> dict:
    """The onset where the axisymmetric solve fails just past it (Newton does not converge
    onto the unstable symmetric branch): the zero of the lowest eigenvalue extrapolated
    linearly from the last two states, accepted only where it lies in (last g, g_fail], with
    ``onset_by`` "extrapolation"; else ``RuntimeError``."""
    if len(scan) >= 2:
        (g1, l1, _), (g2, l2, n2) = scan[-2], scan[-1]
        slope = (l2 - l1) / (g2 - g1)
        if slope < 0 and g2 < g2 + l2 / -slope <= g_fail:
            return {"g_w": g2 + l2 / -slope, "mode": int(n2), "bracket": [g2, g_fail],
                    "onset_by": "extrapolation", "scan": scan, "n_theta": n_theta,
                    "n_r": n_r, "pattern": pattern, "kappa": tube.kappa_rel,
                    "wall_time_s": time.perf_counter() - t0}
    raise RuntimeError(f"axisymmetric solve at g={g_fail:.5f} failed before the lowest "
                       "eigenvalue reached zero: the onset lies beyond what this mesh can follow")


def _inner_ratio(g, ab, gap, layers, confinement=None):
    """λr/λθ at the inner surface of the closed-form state at g."""
    if confinement is not None:
        lam_r, lam_t = theory.bonded_state(g, ab, layers, confinement.mu,
                                           confinement.outer).stretches(ab)
        return float(lam_r / lam_t)
    if layers is None:
        return float(theory.stretch_ratio_inner(g, ab, gap))
    lam_r, lam_t = theory.layered_state(g, ab, layers, gap).stretches(ab)
    return float(lam_r / lam_t)


def stability_report(ab: float, gap: float = 0.0, n_theta: int = 128, n_r: int = 16,
                     n_max: int = 60, K: int = 40, pattern: str = "alternating",
                     kappa: float = 3e4, progress=None, layers=None,
                     g_start: float | None = None, volumetric: str = "element",
                     confinement=None) -> dict:
    """FE and ODE wrinkling onsets side by side (the ``jaxgrow stability`` JSON); ``layers``:
    a layered tube (:class:`jaxgrow.layers.Layers`); ``g_start``, ``volumetric``,
    ``confinement`` (bonded): see :func:`fe_wrinkling`."""
    g_ode, n_ode, table = wrinkling.wrinkling_onset(ab, gap, n_max=n_max, K=K, layers=layers,
                                                    confinement=confinement)
    fe = fe_wrinkling(ab, gap, n_theta=n_theta, n_r=n_r, pattern=pattern, kappa=kappa,
                      progress=progress, layers=layers, g_start=g_start,
                      volumetric=volumetric, confinement=confinement)
    finite = {n: g for n, g in table.items() if g is not None}
    flat = sorted(n for n, g in finite.items() if g_ode is not None and g <= g_ode * (1 + 1e-3))
    out = {
        "ab": ab, "gap": gap, "volumetric": volumetric,
        "g_w": fe["g_w"], "mode": fe["mode"],
        "g_w_ode": g_ode, "mode_ode": n_ode,
        "relative_difference": (None if fe["g_w"] is None or g_ode is None
                                else fe["g_w"] / g_ode - 1.0),
        "ode_modes_within_0.1_percent": flat,
        "ode_g_by_mode": {str(n): g for n, g in finite.items()},
        "fe": fe,
        "stretch_ratio_inner_at_g_w_ode": (None if g_ode is None else _inner_ratio(
            g_ode, ab, gap, layers, confinement)),
    }
    if confinement is not None:
        out["confinement"] = confinement.describe(n_theta)
    if layers is not None:
        out["layers"] = layers.describe()
    if out["relative_difference"] is not None and not math.isfinite(out["relative_difference"]):
        out["relative_difference"] = None
    return out
