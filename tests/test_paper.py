"""``jaxgrow figures evolution``: whole-pipeline runs (slow and longrun tiers; the files and
verdicts of ``jaxgrow paper --quick`` are in tests/test_paper_verdicts.py)."""

import json
import os

import pytest

from jaxgrow import theory

@pytest.mark.longrun
@pytest.mark.timeout(1800)  # beside the slow tests of the other worker, on 2 cores
def test_evolution_runs_reproduce_the_paper_and_every_state_is_valid(tmp_path):
    """The evolution runs of Figs 7 and 8 at the default resolution (128×16, 0.01 h), as
    ``jaxgrow figures evolution`` runs them (two processes). Fig. 9 (A/B = 0.75) is left to
    ``paper --quick``'s verdicts on 64×8 (tests/test_paper_verdicts.py): at 128×16 its lift
    is marginal (docs/guide/self-contact.md) and its run is the CI's largest cost after Fig. 8."""
    from jaxgrow.figures import evolution_figures
    from jaxgrow.runner import EVOLUTION_RUNS

    files = evolution_figures(tmp_path, jobs=2, runs=tuple(r for r in EVOLUTION_RUNS
                                                          if r[2] in (7, 8)))
    runs = json.loads((tmp_path / "figures_evolution.json").read_text())["runs"]
    for name in files:
        assert os.path.getsize(name) > 1000
    for key, r in runs.items():
        assert r["invalid_states_g"] == [], key      # the independent geometric checker
        assert r["accepted_states"] > 20
    assert sorted(runs) == ["fig7", "fig8"]
    thick, thin = runs["fig7"], runs["fig8"]
    # A/B = 0.6: creases within 5 % of the closed-form g_c, stays on the wall to g = 1.24
    assert thick["status"] == "converged" and thick["g_end"] == pytest.approx(1.24)
    assert abs(thick["events"]["crease"] / theory.g_crease(0.6) - 1) < 0.05
    assert thick["events"]["detach"] is None
    assert max(thick["path"]["active_inner_contacts"]) > 0   # the creases fold shut
    # A/B = 0.9: detaches before any crease and runs on to g ≥ 1.8
    assert thin["events"]["detach"] is not None
    assert thin["events"]["crease"] is None or thin["events"]["crease"] > thin["events"]["detach"]
    assert thin["g_end"] >= 1.8
    assert max(thin["path"]["max_wall_gap"]) > 0.5 * (1 - thin["ab"])  # the thin tube's snap


@pytest.mark.slow
def test_evolution_in_two_processes_equals_one(tmp_path):
    """jobs = 2 runs the thin tube (Fig 8) in a spawned process and merges its run into the
    JSON: the same solves as jobs = 1 (a second way of running them), so the same states and
    events, bit for bit, and the runs in the order of EVOLUTION_RUNS."""
    from jaxgrow.figures import evolution_figures

    runs = ((0.6, 1.03, 7, 0.0), (0.9, 1.03, 8, 0.0))
    got = {}
    for jobs in (1, 2):
        out = tmp_path / f"jobs{jobs}"
        files = evolution_figures(out, quick=True, runs=runs, jobs=jobs)
        data = json.loads((out / "figures_evolution.json").read_text())
        assert data["jobs"] == jobs and data["wall_time_s"] > 0
        assert sorted(os.path.basename(f) for f in files) == sorted(
            ["fig7_evolution_ab0.6.png", "fig8_evolution_ab0.9.png", "figures_evolution.json"])
        assert not (out / "figures_evolution_fig8.json").exists()
        got[jobs] = data
    assert list(got[2]["runs"]) == ["fig7", "fig8"] and got[2]["second_process"] == "fig8"
    for key in ("fig7", "fig8"):
        a, b = got[1]["runs"][key], got[2]["runs"][key]
        assert a["path"] == b["path"] and a["events"] == b["events"], key
        assert a["accepted_states"] == b["accepted_states"] >= 3
