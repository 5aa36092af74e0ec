"""``jaxgrow figures evolution``: whole-pipeline runs (slow and longrun tiers; the files and
verdicts of ``jaxgrow paper --quick`` are in tests/test_paper_verdicts.py)."""

import json
import os

import pytest

from jaxgrow import theory

@pytest.mark.longrun
@pytest.mark.timeout(1800)  # beside the slow tests of the other worker, on 2 cores
def test_evolution_runs_reproduce_the_paper_and_every_state_is_valid(tmp_path):
    """The three evolution runs at the default resolution (128×16, 0.01 h), as ``jaxgrow
    figures evolution`` runs them (two processes; ~8 min on 2 cores with an empty compile
    cache)."""
    from jaxgrow.figures import evolution_figures

    files = evolution_figures(tmp_path, jobs=2)
    runs = json.loads((tmp_path / "figures_evolution.json").read_text())["runs"]
    for name in files:
        assert os.path.getsize(name) > 1000
    for key, r in runs.items():
        assert r["invalid_states_g"] == [], key      # the independent geometric checker
        assert r["accepted_states"] > 20
    thick, mid, thin = runs["fig7"], runs["fig9"], runs["fig8"]
    # A/B = 0.6: creases within 5 % of the closed-form g_c, stays on the wall to g = 1.24
    assert thick["status"] == "converged" and thick["g_end"] == pytest.approx(1.24)
    assert abs(thick["events"]["crease"] / theory.g_crease(0.6) - 1) < 0.05
    assert thick["events"]["detach"] is None
    assert max(thick["path"]["active_inner_contacts"]) > 0   # the creases fold shut
    # A/B = 0.9: detaches before any crease and runs on to g ≥ 1.8
    assert thin["events"]["detach"] is not None
    assert thin["events"]["crease"] is None or thin["events"]["crease"] > thin["events"]["detach"]
    assert thin["g_end"] >= 1.8
    # A/B = 0.75 (the paper: a crease first, then detachment). Here the creases come first
    # and the outer surface lifts only a little: by 0.5-2.3 % of h over the random
    # imperfections of seeds 0-2, so whether it passes the 1 % h "detach" threshold depends
    # on the crease pattern the imperfection selects (docs/guide/self-contact.md, "A/B = 0.75"). Asserted: the
    # crease, no detachment before it, and no large lift (a snap inward, as A/B = 0.9 has,
    # moves the outer surface by a sizeable fraction of h).
    assert mid["events"]["crease"] is not None, mid["events"]
    assert mid["events"]["detach"] is None or mid["events"]["detach"] > mid["events"]["crease"]
    assert max(mid["path"]["max_wall_gap"]) < 0.05 * (1 - mid["ab"]), mid["events"]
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
