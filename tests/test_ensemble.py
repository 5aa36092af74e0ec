"""jaxgrow.ensemble and ``jaxgrow phase --seeds``: one sweep per imperfection seed, summarised
per case (phase fractions, event spreads)."""

import csv
import json

import pytest

from jaxgrow.cli import main
from jaxgrow.ensemble import summarize


def _row(ab, phase, crease=None, detach=None, complete=True):
    return {"key": f"ab{ab:.4f}_gap0.0000", "ab": ab, "gap": 0.0, "phase": phase,
            "complete": complete, "g_crease": crease, "g_detach": detach}


def test_fractions_and_spreads_count_the_complete_members_only():
    rows = summarize({
        0: [_row(0.6, "crease", 1.17), _row(0.9, "detach", detach=1.80)],
        1: [_row(0.6, "crease", 1.19), _row(0.9, "detach", detach=1.84)],
        2: [_row(0.6, "crease-then-detach", 1.18, 1.30), _row(0.9, "detach", detach=1.82)],
        3: [_row(0.6, "undetermined", complete=False), _row(0.9, "detach", detach=1.90)],
    })
    a, b = rows
    assert (a["members"], a["complete"]) == (4, 3)
    assert a["phase_fractions"] == pytest.approx({"crease": 2 / 3, "crease-then-detach": 1 / 3})
    assert a["majority_phase"] == "crease" and not a["robust"]
    assert a["seeds_by_phase"] == {"crease": [0, 1], "crease-then-detach": [2]}
    assert (a["g_crease_n"], a["g_crease_min"], a["g_crease_median"], a["g_crease_max"]) == \
        (3, 1.17, 1.18, 1.19)
    assert a["g_detach_n"] == 1 and a["g_detach_median"] == 1.30
    assert b["robust"] and b["phase_fractions"] == {"detach": 1.0}
    assert b["g_detach_median"] == pytest.approx(1.83) and b["g_crease_n"] == 0
    assert b["g_crease_min"] is None


def _fake_batches(monkeypatch):
    """run_batch replaced by a stand-in whose phase and events depend on the seed: A/B 0.6
    creases for seeds 0 and 1 and creases then detaches for seed 2; A/B 0.9 detaches."""
    from jaxgrow import sweep

    def run_batch(cases, settings, method="vmap", progress=None):
        out = []
        for c in cases:
            r = sweep._failed_case(c, settings, "")
            s = settings.seed
            phase = ("detach" if c.ab > 0.8 else "crease" if s < 2 else "crease-then-detach")
            r.update(status="complete", complete=True, phase=phase, g_end=1.2,
                     events=dict(r["events"], crease=None if c.ab > 0.8 else 1.16 + 0.01 * s,
                                 detach=1.8 + 0.01 * s if c.ab > 0.8 else
                                 (1.3 if s == 2 else None)))
            r["timing"] = {}
            out.append(r)
        return out
    monkeypatch.setattr(sweep, "run_batch", run_batch)


def test_cli_phase_seeds_writes_each_member_and_the_ensemble(tmp_path, capsys, monkeypatch):
    _fake_batches(monkeypatch)
    out = tmp_path / "ens"
    code = main(["phase", "--ab", "0.6,0.9", "--seeds", "3", "--n-theta", "32", "--n-r", "4",
                 "--quiet", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    for k in range(3):
        member = json.loads((out / f"seed{k}" / "results.json").read_text())
        assert member["settings"]["seed"] == k and (out / f"seed{k}" / "phase.png").exists()
    ens = json.loads((out / "ensemble.json").read_text())
    assert ens["seeds"] == [0, 1, 2] and "seed" not in ens["settings"]
    a, b = ens["cases"]
    assert a["phase_fractions"] == pytest.approx({"crease": 2 / 3, "crease-then-detach": 1 / 3})
    assert (a["g_crease_min"], a["g_crease_max"]) == pytest.approx((1.16, 1.18))
    assert b["robust"] and b["g_detach_median"] == pytest.approx(1.81)
    with open(out / "ensemble.csv") as fh:
        table = list(csv.DictReader(fh))
    assert table[0]["phase_fractions"] == "crease:0.6667;crease-then-detach:0.3333"
    assert table[1]["robust"] == "True" and table[1]["g_crease_min"] == ""
    assert (out / "ensemble.png").stat().st_size > 1000
    assert "crease 0.67, crease-then-detach 0.33" in printed


def test_cli_phase_amplitudes_run_one_member_per_amplitude_and_seed(tmp_path, capsys,
                                                                    monkeypatch):
    """--amplitudes 0.005,0.02 --seeds 2: four members, each in ampA/seedK with its own
    imperfection and seed; the fake's phase depends on the seed only (seeds 0 and 1 crease
    at A/B 0.6), so every case is robust, and the crease g spreads over the seeds (1.16,
    1.17) twice."""
    _fake_batches(monkeypatch)
    out = tmp_path / "amp"
    code = main(["phase", "--ab", "0.6,0.9", "--seeds", "2", "--amplitudes", "0.005,0.02",
                 "--n-theta", "32", "--n-r", "4", "--quiet", "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0, printed
    labels = [f"amp{a}/seed{k}" for a in ("0.005", "0.02") for k in range(2)]
    for label in labels:
        st = json.loads((out / label / "results.json").read_text())["settings"]
        assert (st["imperfection"], st["seed"]) == (float(label[3:label.index("/")]),
                                                    int(label[-1]))
    ens = json.loads((out / "ensemble.json").read_text())
    assert ens["amplitudes"] == [0.005, 0.02] and ens["members"] == labels
    assert ens["seeds"] == [0, 1] and "imperfection" not in ens["settings"]
    a, b = ens["cases"]
    assert a["members"] == a["complete"] == 4 and a["robust"]
    assert a["seeds_by_phase"] == {"crease": labels}
    assert (a["g_crease_n"], a["g_crease_min"], a["g_crease_max"]) == pytest.approx(
        (4, 1.16, 1.17))
    assert b["phase_fractions"] == {"detach": 1.0}
    assert "4 members" in printed and (out / "ensemble.png").stat().st_size > 1000


@pytest.mark.parametrize("argv, needle", [
    (["--seeds", "1"], "--seeds must lie in [2, 64]"),
    (["--seeds", "3", "--seed", "2"], "neither --seed nor --mode"),
    (["--seeds", "3", "--imperfection", "0"], "give --imperfection > 0"),
    (["--amplitudes", "0.01"], "two members at least"),
    (["--amplitudes", "0.01,0.02", "--imperfection", "0.01"], "not both"),
    (["--amplitudes", "0.01,0.3"], "--amplitudes values must lie in (0.0, 0.2)"),
    (["--amplitudes", "0.01,0.01"], "repeats"),
    (["--amplitudes", "0.01,0.02", "--seed", "1"], "neither --seed nor --mode"),
])
def test_cli_seeds_options_are_checked_in_one_line(tmp_path, capsys, argv, needle):
    code = main(["phase", "--ab", "0.6", *argv, "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1, err
    assert not (tmp_path / "o").exists()


def _fraction_text(fractions):
    return ", ".join(f"{phase} {value:.1f}" for phase, value in fractions.items())


def _span(lo, hi):
    if lo is None:
        return "–"
    a, b = f"{lo:.4f}", f"{hi:.4f}"
    return a if a == b else f"{a}–{b}"


@pytest.mark.parametrize("doc, folder, cells", [
    ("docs/guide/sweeps.md", "phase_ensemble_64x8", False),
    ("benchmarks/README.md", "phase_ensemble_64x8_ab10", True)])
def test_the_ensemble_tables_are_the_committed_results(doc, folder, cells):
    """Each published ensemble table row is its committed ensemble.json case: the phase
    fractions and the crease/detach spreads; in the full table also the cells per wavelength
    that 64 cells around give the 1D calculation's largest flat-minimum mode."""
    import pathlib

    from jaxgrow.resolution import cells_per_wavelength, critical_modes

    root = pathlib.Path(__file__).resolve().parents[1]
    data = json.loads((root / "benchmarks" / "results" / folder / "ensemble.json").read_text())
    text = (root / doc).read_text()
    for case in data["cases"]:
        row = next(ln for ln in text.splitlines() if ln.startswith(f"| {case['ab']:g} | "))
        cols = [c.strip() for c in row.strip("|").split("|")]
        assert cols[1] == _fraction_text(case["phase_fractions"]), row
        if cells:
            assert cols[2] == _span(case["g_crease_min"], case["g_crease_max"]), row
            assert cols[3] == _span(case["g_detach_min"], case["g_detach_max"]), row
            modes = critical_modes(case["ab"])
            assert cols[4] == f"{cells_per_wavelength(64, modes.n_max):.1f}", row
        else:
            crease = " / ".join(f"{case[f'g_crease_{k}']:.4f}" for k in ("min", "median", "max")
                                ) if case["g_crease_n"] else "–"
            assert cols[2] == crease, row


def _fake_threshold(monkeypatch, threshold):
    """run_batch replaced by a stand-in that creases below A/B = threshold(seed) and detaches
    at and above it."""
    from jaxgrow import sweep

    def run_batch(cases, settings, method="vmap", progress=None):
        out = []
        for c in cases:
            r = sweep._failed_case(c, settings, "")
            below = c.ab < threshold(settings.seed)
            r.update(status="complete", complete=True, phase="crease" if below else "detach",
                     g_end=1.2, events=dict(r["events"], crease=1.2 if below else None,
                                            detach=None if below else 1.8))
            r["timing"] = {}
            out.append(r)
        return out
    monkeypatch.setattr(sweep, "run_batch", run_batch)


@pytest.mark.parametrize("seeds", [None, 3])
def test_phase_refine_bisects_toward_the_boundary(tmp_path, capsys, monkeypatch, seeds):
    """--refine 3 on A/B 0.5, 0.9 with a stand-in whose phase changes at A/B = 0.72 (for an
    ensemble: at 0.70, 0.72, 0.74 for seeds 0, 1, 2, so the majority changes at 0.72): three
    rounds add 0.7, 0.8, 0.75, and the boundary interval [0.7, 0.75], 0.4/2³ wide, holds the
    threshold."""
    _fake_threshold(monkeypatch, lambda s: 0.72 if seeds is None else 0.70 + 0.02 * s)
    out = tmp_path / "bis"
    extra = [] if seeds is None else ["--seeds", str(seeds)]
    code = main(["phase", "--ab", "0.5,0.9", "--refine", "3", "--n-theta", "32", "--n-r", "4",
                 "--quiet", "--out", str(out), *extra])
    capsys.readouterr()
    assert code == 0
    member = out if seeds is None else out / "seed1"
    res = json.loads((member / "results.json").read_text())
    assert [r["ab"] for r in res["cases"]] == [0.5, 0.7, 0.75, 0.8, 0.9]
    if seeds is None:
        bounds = res["phase_boundaries"]
    else:
        cases = json.loads((out / "ensemble.json").read_text())["cases"]
        assert [r["majority_phase"] for r in cases] == ["crease", "crease", "detach",
                                                         "detach", "detach"]
        assert cases[1]["phase_fractions"] == pytest.approx({"crease": 2 / 3, "detach": 1 / 3})
        return
    assert [(b["between"], b["from"], b["to"]) for b in bounds] == [([0.7, 0.75], "crease",
                                                                      "detach")]


def test_phase_refine_refuses_out_of_range_and_a_parameter_diagram(tmp_path, capsys):
    for extra in (["--refine", "7"], ["--refine", "1", "--inner-layer", "0.2",
                                      "--mu-ratio", "10"]):
        code = main(["phase", "--ab", "0.6,0.9", "--quiet", "--out", str(tmp_path / "x"),
                     *extra])
        assert code == 2
        assert "--refine" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
