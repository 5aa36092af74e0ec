"""The figure of a parameter diagram (:mod:`jaxgrow.parameter_phase`).

Over the inner layer (T, M): one marker per case at (M, T) on a log M axis, coloured by its
first event (wrinkle, crease, detach, none), labelled with the fold count after wrinkling
and the 1D flat minimum; hollow where the mesh cannot carry the 1D modes. Over μ_c/μ: the g of each
event against μ_c/μ (log axis), with the phase of each case written above it.
"""

from __future__ import annotations

import numpy as np

from .plotting import new_figure, save

__all__ = ["diagram_figure", "FIRST_EVENT_COLOURS"]

#: marker colour of each first event
FIRST_EVENT_COLOURS = {"wrinkle": "tab:green", "crease": "tab:blue", "detach": "tab:red",
                       "none": "0.6"}
EVENT_MARKERS = {"g_wrinkle": ("wrinkle", "s", "tab:green"), "g_crease": ("crease", "o", "tab:blue"),
                 "g_detach": ("detach", "^", "tab:red"),
                 "g_period_doubling": ("period doubling", "D", "tab:purple")}


def _first(phase):
    return None if phase is None else phase.split("-then-")[0]


def _layer_axes(ax, rows):
    seen = set()
    for r in rows:
        first, resolved = _first(r["mesh_phase"]), r["phase"] is not None
        colour = FIRST_EVENT_COLOURS.get(first, "0.6")
        label = None if (first, resolved) in seen else \
            (first if resolved else f"{first} (unresolved mesh)")
        seen.add((first, resolved))
        ax.scatter([r["mu_ratio"]], [r["thickness"]], s=140, marker="o", label=label,
                   facecolors=colour if resolved else "none", edgecolors=colour)
        text = "–" if r["folds"] is None else f"{r['folds']} ({r['flat_minimum']})"
        ax.annotate(text, (r["mu_ratio"], r["thickness"]), textcoords="offset points",
                    xytext=(0, 10), ha="center", fontsize=7)
        later = (r["mesh_phase"] or "").split("-then-")[1:]
        if later:
            ax.annotate("then " + ", ".join(later), (r["mu_ratio"], r["thickness"]),
                        textcoords="offset points", xytext=(0, -16), ha="center", fontsize=6)
    ax.set_xscale("log")
    ax.set_xlabel("modulus ratio M = μ_inner/μ_outer")
    ax.set_ylabel("inner layer thickness fraction T")
    ms = [r["mu_ratio"] for r in rows]
    ts = [r["thickness"] for r in rows]
    ax.set_xlim(min(ms) / 1.6, max(ms) * 1.6)
    ax.set_ylim(min(ts) - 0.08, max(ts) + 0.08)
    ax.legend(fontsize=7, loc="best", title="first event", title_fontsize=7)


def _confinement_axes(ax, rows):
    rows = sorted(rows, key=lambda r: r["mu_confinement"])
    x = np.array([r["mu_confinement"] for r in rows])
    for col, (label, marker, colour) in EVENT_MARKERS.items():
        y = np.array([np.nan if r[col] is None else r[col] for r in rows], float)
        if np.isfinite(y).any():
            ax.plot(x, y, marker=marker, color=colour, ls="-", label=label)
    for col, ls, what in (("g_crease_hong", ":", "rigid wall: crease (Hong)"),
                          ("g_w_1d", "--", "rigid wall: wrinkle (1D)")):
        if rows[0][col] is not None:
            ax.axhline(rows[0][col], color="0.4", ls=ls, lw=1, label=what)
    for r in rows:
        ax.annotate((r["phase"] or "unresolved").replace("-then-", "\n→ "),
                    (r["mu_confinement"], 1.0), xycoords=("data", "axes fraction"),
                    xytext=(0, -6), textcoords="offset points", ha="center", va="top",
                    fontsize=6)
    ax.set_xscale("log")
    ax.set_xlim(x.min() / 2, x.max() * 2)
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, hi + 0.25 * (hi - lo))  # room for the phase labels
    ax.set_xlabel("confinement stiffness μ_c/μ")
    ax.set_ylabel("growth ratio g of the event")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7, loc="center right")


def diagram_figure(settings, rows, path):
    """Write the diagram of ``rows`` (:func:`jaxgrow.parameter_phase.table_row` dicts) to
    ``path`` (PNG): over (M, T) where the cases vary the layer, else over μ_c/μ."""
    fig, ax = new_figure(6.0, 4.4)
    layered = len({(r["thickness"], r["mu_ratio"]) for r in rows}) > 1 or \
        all(r["mu_confinement"] is None for r in rows)
    if layered and all(r["thickness"] is not None for r in rows):
        _layer_axes(ax, rows)
    elif all(r["mu_confinement"] is not None for r in rows):
        _confinement_axes(ax, rows)
    else:
        ax.text(0.5, 0.5, "one material in the rigid wall: nothing to plot over",
                transform=ax.transAxes, ha="center")
    mesh = sorted({(r["n_theta"], r["n_r"]) for r in rows})
    words = ", ".join(f"{a}×{b}" for a, b in mesh)
    ax.set_title(f"A/B = {settings.ab:g}, grow {settings.grow}, {settings.confinement} "
                 f"confinement; mesh {words}; imperfection {settings.imperfection:g} h",
                 fontsize=8)
    caption = ("labels: folds after wrinkling (the 1D flat minimum; – no wrinkle); hollow: "
               "the mesh cannot carry the 1D modes" if layered else None)
    save(fig, path, caption=caption)
    return path
