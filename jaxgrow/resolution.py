"""Meshes chosen from the modes they must carry.

A forward run can only fold its inner surface into a mode the mesh can represent: with linear
triangles, nearly incompressible, a wave needs several cells per wavelength before its
stiffness is near the continuum's (below ~4 it is locked out and the tube does something
else first: the thin tube A/B = 0.9, whose first unstable mode is n ≈ 33, detaches first on
128 cells around and creases first on 256). The critical mode comes from the independent 1D
wrinkling calculation (:func:`jaxgrow.wrinkling.wrinkling_onset`): its flat minimum (every
mode whose onset lies within ``flat`` of the smallest, 0.1 % by default) is the set of modes
the mesh must carry, and n_θ is chosen for its largest member.

Through the wall, n_r is the smallest (≥ ``min_n_r``) whose innermost cells are no taller than
wide (first radial cell h(1/n_r)^p of the grading p against the circumferential width 2πA/n_θ):
a crease is a surface feature of the size of those cells. Every layer of a layered tube keeps its
``min_layer_cells``.

These are necessary, not sufficient: an onset still moves with the mesh (a crease's Maxwell
g converges slowly, see the stability guide), so a number about an instability needs at
least two resolutions, e.g. :func:`resolved_mesh` and its refinement by 2 in both directions.
"""

from __future__ import annotations

import dataclasses
import math

from . import wrinkling

__all__ = ["CriticalModes", "critical_modes", "MeshChoice", "resolved_mesh",
           "cells_per_wavelength", "DEFAULT_CELLS_PER_WAVELENGTH", "MIN_CELLS_PER_WAVELENGTH",
           "MAX_MODE"]

#: cells per wavelength of the largest critical mode that :func:`resolved_mesh` gives
DEFAULT_CELLS_PER_WAVELENGTH = 8
#: the largest mode number :func:`critical_modes` scans
MAX_MODE = 320
#: below this a mesh cannot carry the mode: its events are no answer (the module doc)
MIN_CELLS_PER_WAVELENGTH = 6


@dataclasses.dataclass(frozen=True)
class CriticalModes:
    """The inner surface's first unstable modes (1D wrinkling calculation).

    Attributes:
        g_w: smallest onset g over the modes (None: none before closure).
        n_w: its mode number.
        flat: mode numbers whose onset lies within ``flat_tolerance`` of g_w, ascending.
        flat_tolerance: the relative tolerance of ``flat``.
    """

    g_w: float | None
    n_w: int | None
    flat: tuple
    flat_tolerance: float

    @property
    def n_max(self) -> int | None:
        """The largest mode of the flat minimum (the one the mesh must carry)."""
        return max(self.flat) if self.flat else None


def critical_modes(ab: float, gap: float = 0.0, layers=None, n_max: int = 80,
                   flat: float = 1e-3) -> CriticalModes:
    """:class:`CriticalModes` of the tube (A/B = ``ab``, δ/h = ``gap``, ``layers`` or one
    material) from :func:`jaxgrow.wrinkling.wrinkling_onset` over n = 1 … ``n_max`` (doubled,
    up to MAX_MODE, while the flat minimum reaches the scan's last mode)."""
    while True:
        g_w, n_w, table = wrinkling.wrinkling_onset(ab, gap, n_max=n_max, layers=layers)
        if g_w is None:
            return CriticalModes(None, None, (), flat)
        modes = tuple(sorted(n for n, g in table.items()
                             if g is not None and (g - 1.0) <= (1.0 + flat) * (g_w - 1.0)))
        if modes[-1] < n_max or n_max >= MAX_MODE:
            return CriticalModes(float(g_w), int(n_w), modes, flat)
        n_max = min(2 * n_max, MAX_MODE)  # the flat minimum runs past the scan: widen it


def cells_per_wavelength(n_theta: int, mode: int) -> float:
    """Cells around per wavelength of circumferential mode ``mode``: n_θ / n."""
    return n_theta / mode


@dataclasses.dataclass(frozen=True)
class MeshChoice:
    """A mesh resolution and why (:func:`resolved_mesh`).

    Attributes:
        n_theta, n_r, grading: the :func:`jaxgrow.mesh.annulus_mesh` arguments.
        modes: the :class:`CriticalModes` it was chosen for.
        cells_per_wavelength: n_θ over the flat minimum's largest mode.
        inner_aspect: the innermost cells' circumferential width over their radial size.
    """

    n_theta: int
    n_r: int
    grading: float
    modes: CriticalModes
    cells_per_wavelength: float
    inner_aspect: float

    def mesh_kwargs(self) -> dict:
        """Keyword arguments for :func:`jaxgrow.mesh.annulus_mesh`."""
        return {"n_theta": self.n_theta, "n_r": self.n_r, "grading": self.grading}

    def describe(self) -> dict:
        """JSON-ready description (for results files)."""
        m = self.modes
        return {"n_theta": self.n_theta, "n_r": self.n_r, "grading": self.grading,
                "critical_g_1d": m.g_w, "critical_mode_1d": m.n_w, "flat_minimum": list(m.flat),
                "cells_per_wavelength": self.cells_per_wavelength,
                "inner_aspect": self.inner_aspect}


def _round_up(n: float, multiple: int) -> int:
    return int(multiple * math.ceil(n / multiple - 1e-12))


def resolved_mesh(ab: float, gap: float = 0.0, layers=None,
                  cells: float = DEFAULT_CELLS_PER_WAVELENGTH, grading: float = 1.5,
                  min_n_theta: int = 64, min_n_r: int = 8, max_n_r: int = 128,
                  multiple: int = 16) -> MeshChoice:
    """The coarsest mesh with ``cells`` cells per wavelength of every mode in the 1D flat
    minimum (n_θ a multiple of ``multiple``, ≥ ``min_n_theta``) and innermost cells no taller
    than wide: n_r the smallest ≥ ``min_n_r`` with h (1/n_r)^p ≤ 2πA/n_θ (p = ``grading``),
    capped at ``max_n_r``. ``ValueError`` when the tube has no wrinkling mode before closure
    (nothing to resolve: choose the mesh from the base state)."""
    if not (math.isfinite(cells) and cells >= 1):
        raise ValueError(f"cells per wavelength must be ≥ 1; got {cells}")
    modes = critical_modes(ab, gap, layers)
    if modes.n_max is None:
        raise ValueError(f"A/B = {ab}: no inner-surface mode becomes unstable before the lumen "
                         "closes; there is no critical mode to resolve")
    n_theta = max(min_n_theta, _round_up(cells * modes.n_max, multiple))
    h, width = 1.0 - ab, 2.0 * math.pi * ab / n_theta
    n_r = min_n_r
    while n_r < max_n_r and h * (1.0 / n_r) ** grading > width:
        n_r += 1
    return MeshChoice(n_theta, n_r, float(grading), modes,
                      cells_per_wavelength(n_theta, modes.n_max),
                      width / (h * (1.0 / n_r) ** grading))
