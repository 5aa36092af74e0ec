"""``jaxgrow paper --quick``: each figure's verdict is the one the user guide gives, and no run
behind it failed or left an invalid state, and every figure and the report are written.
Slow tier: the command takes ~4 min on an idle 2-core machine, run once for all the tests
here."""

import json
import re

import numpy as np
import pytest

from jaxgrow.cli import main

# one worker for the module: its fixture (the whole `paper --quick`) is computed once
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("paper_quick")]

#: the verdict of each section (None: a section with no verdict, the closed form or a
#: description only). Figs 2 and 6: the FE against the closed form; 7, 8: the paper's phases;
#: 9: on the quick 64×8 mesh the A/B = 0.75 tube lifts by well over 1 % of h after its creases
#: (docs/guide/self-contact.md, "A/B = 0.75", the 64×8 row), so crease-then-detach, as the paper (at the default
#: resolution the lift is marginal); 10: thick tubes crease, thin ones detach; 12: the model
#: predicts the zero-gap morphology at every gap, the paper a sequence (docs/guide/sweeps.md, "The gap
#: question"); 13: a description.
VERDICTS = {2: "agrees", 3: None, 4: None, 6: "agrees", 7: "agrees", 8: "agrees", 9: "agrees",
            10: "agrees", 12: "disagrees", 13: None}


@pytest.fixture(scope="module")
def quick_paper(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def _json(path):
    return json.loads(path.read_text())


def test_each_figure_agrees_or_disagrees_as_the_readme_says(quick_paper):
    sections = _json(quick_paper / "paper.json")["sections"]
    seen = {}
    for s in sections:
        n = int(re.match(r"Fig\. (\d+):", s["title"]).group(1))
        verdicts = re.findall(r"\*\*(agrees|disagrees)\*\*", s["text"])
        assert len(verdicts) <= 1, s["text"]
        seen[n] = verdicts[0] if verdicts else None
    assert seen == VERDICTS
    fig12 = next(s["text"] for s in sections if s["title"].startswith("Fig. 12:"))
    assert "The gap question" in fig12
    md = (quick_paper / "report.md").read_text()
    for word in ("agrees", "disagrees"):  # the report says the same
        assert md.count(f"**{word}**") == list(VERDICTS.values()).count(word)


def test_no_run_behind_the_report_failed_or_left_an_invalid_state(quick_paper):
    """Every evolution (Figs 7, 8, 9, 13) reached its g_max with every accepted state valid
    by the independent geometric checker; every sweep case (Figs 10, 12) finished; and the
    gap sweep's crease/g₀ is the same at both gaps to 1 % (the reason Fig. 12 disagrees)."""
    evo = _json(quick_paper / "evolution" / "figures_evolution.json")["runs"]
    evo["fig13"] = _json(quick_paper / "evolution" / "figures_gap_evolution.json")["runs"]["fig13"]
    assert sorted(evo) == ["fig13", "fig7", "fig8", "fig9"]
    for key, r in evo.items():
        assert r["status"] == "converged", (key, r["message"])
        assert r["invalid_states_g"] == [] and r["accepted_states"] > 20, key
    assert [evo[k]["phase"] for k in ("fig7", "fig8", "fig9")] == ["crease", "detach",
                                                                   "crease-then-detach"]
    rows = _json(quick_paper / "phase" / "results.json")["cases"]
    assert [(r["ab"], r["complete"]) for r in rows] == [(0.6, True), (0.75, True), (0.9, True)]
    gap = _json(quick_paper / "gap" / "results.json")["cases"]
    assert [(r["gap"], r["complete"], r["status"]) for r in gap] == [
        (0.0, True, "converged"), (0.8, True, "converged")]
    scaled = [r["g_crease_scaled"] for r in gap]
    assert abs(scaled[1] / scaled[0] - 1) < 0.01


def test_paper_quick_writes_every_figure_and_the_report(quick_paper):
    tmp_path = quick_paper
    data = json.loads((tmp_path / "paper.json").read_text())
    titles = [s["title"] for s in data["sections"]]
    for n in (2, 3, 4, 6, 7, 8, 9, 10, 12, 13):
        assert any(t.startswith(f"Fig. {n}:") for t in titles), n
    for s in data["sections"]:
        assert (tmp_path / s["figure"]).stat().st_size > 1000, s["figure"]
    md = (tmp_path / "report.md").read_text()
    assert md.count("![") == len(data["sections"])
    assert "<img" in (tmp_path / "report.html").read_text()
    # the Fig. 6 sentence quotes the error in figures_base.json
    base = json.loads((tmp_path / "base" / "figures_base.json").read_text())
    err = np.asarray(base["fig6"]["rel_error"])[np.asarray(base["fig6"]["g"]) <= 1.15 + 1e-9]
    assert f"{err.max():.1e}" in md
