"""Figures a reader can read: one colour scale and a colour bar on the multi-panel field
figures, the wall drawn, each panel labelled with its g; a legend entry for every marker and
phase band of the phase and gap figures. Checked on the matplotlib objects."""

import json

import numpy as np
import pytest

import jaxgrow as jg
from jaxgrow import figures


def _panels(mesh, gs=(1.1, 1.2, 1.3)):
    rng = np.random.default_rng(0)
    n_el = len(mesh.triangles)
    # three states, each stress field on its own range (as a creasing run has)
    return [{"g": g, "u": 0.01 * k * mesh.nodes.ravel(),
             "von_mises": (k + 1) * rng.random(n_el)} for k, g in enumerate(gs)]


def test_evolution_strip_has_one_colour_scale_and_one_colour_bar():
    from matplotlib.collections import PolyCollection

    mesh = jg.annulus_mesh(0.6, 32, 4)
    panels = _panels(mesh)
    fig = figures.evolution_strip_figure(mesh, panels, wall_radius=1.0)
    field_axes = [ax for ax in fig.axes if any(isinstance(c, PolyCollection)
                                              for c in ax.collections)]
    assert len(field_axes) == 3
    norms = {(c.norm.vmin, c.norm.vmax) for ax in field_axes for c in ax.collections
             if isinstance(c, PolyCollection)}
    assert len(norms) == 1  # the same colour range in every panel
    vmin, vmax = norms.pop()
    allv = np.concatenate([p["von_mises"] for p in panels])
    assert vmin == 0.0 and vmax == pytest.approx(np.percentile(allv, figures.STRIP_PERCENTILE))
    bars = [ax for ax in fig.axes if ax not in field_axes]
    assert len(bars) == 1 and "von Mises" in bars[0].get_ylabel()  # one colour bar, labelled
    for ax, p in zip(field_axes, panels):
        assert ax.get_title() == f"g = {p['g']:.4f}"
        # the wall: a closed circle of radius 1 drawn on every panel
        (line,) = ax.get_lines()
        r = np.hypot(*line.get_data())
        assert np.allclose(r, 1.0)
    import matplotlib.pyplot as plt

    plt.close(fig)


def _results(tmp_path, rows, kind):
    base = dict(complete=True, g_end=1.3, g_crease=None, g_detach=None, g_contact=1.0,
                g_crease_scaled=None, g_detach_scaled=None)
    data = {"cases": [{**base, **r} for r in rows],
            "settings": {"n_theta": 32, "n_r": 4, "imperfection": 0.01}}
    f = tmp_path / f"{kind}.json"
    f.write_text(json.dumps(data))
    return f


def test_phase_figure_legend_names_every_marker_and_band(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    rows = [dict(ab=0.6, gap=0.0, phase="crease", g_crease=1.17),
            dict(ab=0.75, gap=0.0, phase="crease-then-detach", g_crease=1.33, g_detach=1.42),
            dict(ab=0.9, gap=0.0, phase="detach", g_detach=1.78, complete=False, g_end=1.9)]
    f = _results(tmp_path, rows, "phase")
    seen = {}
    monkeypatch.setattr(figures, "save", lambda fig, path, caption=None: seen.update(fig=fig))
    figures.phase_figure(f, tmp_path / "phase.png")
    (ax,) = seen["fig"].axes
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    for want in ("crease (observed)", "detach (observed)", "run ended (incomplete)",
                 "band A: crease", "band B: crease-then-detach", "band C: detach",
                 "run did not finish", "lumen closure"):
        assert want in labels, (want, labels)
    plt.close(seen["fig"])


def test_gap_figure_legend_names_every_marker_and_band(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    rows = [dict(ab=0.6, gap=0.0, phase="crease", g_crease=1.17, g_crease_scaled=1.17),
            dict(ab=0.6, gap=0.8, phase="crease", g_crease=1.54, g_contact=1.32,
                 g_crease_scaled=1.167)]
    f = _results(tmp_path, rows, "gap")
    seen = {}
    monkeypatch.setattr(figures, "save", lambda fig, path, caption=None: seen.update(fig=fig))
    figures.gap_figure(f, tmp_path / "gap.png")
    left = seen["fig"].axes[0]
    labels = [t.get_text() for t in left.get_legend().get_texts()]
    for want in ("crease (observed)", "band A: crease", "contact g₀ = 1 + δ/B"):
        assert want in labels, (want, labels)
    plt.close(seen["fig"])
