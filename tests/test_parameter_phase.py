"""jaxgrow.parameter_phase: the phase order, the settings' checks, the mesh choice against
jaxgrow.resolution, and (slow) a diagram over the inner layer through the command line, its
wrinkle against the independent 1D onset and its fold count against the 1D mode."""

import json
import os

import pytest

from jaxgrow import parameter_phase as pp
from jaxgrow import resolution
from jaxgrow.layers import Layers


def test_phase_is_the_order_of_the_first_events():
    assert pp.phase_of_events({"wrinkle": None, "crease": None, "detach": None}) == "none"
    assert pp.phase_of_events({"wrinkle": 1.05, "crease": 1.2, "detach": None}) == \
        "wrinkle-then-crease"
    assert pp.phase_of_events({"wrinkle": None, "crease": 1.3, "detach": 1.1}) == \
        "detach-then-crease"
    # a tie keeps the order wrinkle, crease, detach
    assert pp.phase_of_events({"wrinkle": None, "crease": 1.1, "detach": 1.1}) == \
        "crease-then-detach"


@pytest.mark.parametrize("kwargs, words", [
    ({"confinement": "soft"}, "confinement must be one of"),
    ({"confinement": "bonded", "gap": 0.1}, "no gap"),
    ({"levels": 3}, "levels"),
    ({"n_theta": 64}, "together"),
    ({"past_event": 0.0}, "past_event"),
    ({"outer": 1.0}, "outer radius"),
])
def test_settings_refuse_bad_values(kwargs, words):
    with pytest.raises(ValueError, match=words):
        pp.ParameterSettings(ab=0.7, **kwargs)


def test_a_case_needs_the_confinement_its_settings_name():
    with pytest.raises(ValueError, match="mu_confinement"):
        pp.run_parameter_case(pp.ParameterSettings(ab=0.6, confinement="elastic"),
                              pp.ParameterCase())
    with pytest.raises(ValueError, match="elastic or bonded"):
        pp.run_parameter_case(pp.ParameterSettings(ab=0.6), pp.ParameterCase(mu_confinement=10.0))


def test_case_keys_and_layers():
    c = pp.ParameterCase(0.1, 30.0)
    assert c.key == "T0.1000_M30.0000"
    assert c.layers(0.7) == Layers.inner_layer(0.7, 0.1, 30.0)
    assert pp.ParameterCase(mu_confinement=1e4).key == "muc1.000e+04"
    assert pp.ParameterCase().layers(0.7) is None


def test_the_mesh_is_resolution_s_choice_and_its_refinement(monkeypatch):
    """Without a mesh, each case's is resolution.resolved_mesh's for its own layers (asked
    with the settings' cells per wavelength and grading); level k multiplies both counts by 2^k."""
    asked = []

    def choice(ab, gap, layers, cells, grading):
        asked.append((ab, gap, layers, cells, grading))
        return resolution.MeshChoice(80, 8, grading, None, cells, 1.0)

    monkeypatch.setattr(resolution, "resolved_mesh", choice)
    s = pp.ParameterSettings(ab=0.7, cells=10, grading=2.0)
    case = pp.ParameterCase(0.3, 30.0)
    assert pp.case_mesh(s, case) == (80, 8)
    assert pp.case_mesh(s, case, level=1) == (160, 16)
    assert asked[0] == (0.7, 0.0, Layers.inner_layer(0.7, 0.3, 30.0), 10, 2.0)
    fixed = pp.ParameterSettings(ab=0.7, n_theta=96, n_r=6)
    assert pp.case_mesh(fixed, case, level=1) == (192, 12)
    assert len(asked) == 2  # a given mesh asks nothing


@pytest.mark.slow
def test_layer_diagram_through_the_command_line(tmp_path, capsys):
    """A/B 0.7, M = 30, T = 0.3 and 0.1 on 64×8. T = 0.3 (1D mode 5, 13 cells per
    wavelength) wrinkles within three steps of the 1D onset (the imperfection's modes grow
    as the onset nears, so the finite amplitude that marks the wrinkle can come a little
    before it or after it), into the 1D mode's fold count within ±1. T = 0.1 (1D modes
    9–12): 64 cells give 5.3 cells per wavelength of mode 12, too few to carry it, so its
    phase is no answer (None) with the reason. Every state passes the independent checker."""
    from jaxgrow.cli import main

    out = tmp_path / "d"
    code = main(["phase", "--ab", "0.7", "--inner-layer", "0.1,0.3", "--mu-ratio", "30",
                 "--n-theta", "64", "--n-r", "8", "--dg", "0.01", "--past-event", "0.02",
                 "--out", str(out), "--quiet"])
    assert code == 0
    doc = json.loads((out / "results.json").read_text())
    rows = {(r["thickness"], r["mu_ratio"]): r for r in doc["cases"]}
    thick, thin = rows[(0.3, 30.0)], rows[(0.1, 30.0)]
    assert thick["phase"].startswith("wrinkle")
    assert abs(thick["g_wrinkle"] - thick["g_w_1d"]) <= 3 * 0.01
    assert abs(thick["folds"] - thick["mode_1d"]) <= 1
    assert thin["phase"] is None and "per wavelength" in thin["unresolved_reason"]
    assert all(r["all_valid"] for r in doc["cases"])
    assert os.path.getsize(out / "phase.png") > 10_000
    assert (out / "results.csv").read_text().count("\n") == 3
    # a rerun resumes: both cases are read back, nothing is run again
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()}
    assert main(["phase", "--ab", "0.7", "--inner-layer", "0.1,0.3", "--mu-ratio", "30",
                 "--n-theta", "64", "--n-r", "8", "--dg", "0.01", "--past-event", "0.02",
                 "--out", str(out), "--quiet"]) == 0
    assert {p.name: p.stat().st_mtime_ns for p in (out / "cases").iterdir()} == before
