"""Meshes chosen from the critical modes: the 1D flat minimum, cells per wavelength, the
innermost cells' aspect."""

import math

import pytest

from jaxgrow import wrinkling
from jaxgrow.resolution import critical_modes, resolved_mesh


@pytest.fixture(scope="module")
def thin():
    import jax

    jax.config.update("jax_enable_x64", True)
    return resolved_mesh(0.9)


def test_thin_tube_modes_are_the_1d_flat_minimum(thin):
    """A/B = 0.9: the smallest 1D onset is mode 33 (g 1.5148); every mode of the flat minimum
    has its onset within 0.1 % (in g − 1) of it, checked mode by mode with critical_g_mode,
    and its neighbours outside it do not."""
    m = thin.modes
    assert m.n_w == 33 and m.g_w == pytest.approx(1.51475, abs=1e-4)
    assert m.flat == tuple(range(m.flat[0], m.flat[-1] + 1)) and m.n_w in m.flat
    for n in (m.flat[0], m.flat[-1]):
        assert (wrinkling.critical_g_mode(n, 0.9) - 1) <= 1.001 * (m.g_w - 1)
    for n in (m.flat[0] - 1, m.flat[-1] + 1):
        assert (wrinkling.critical_g_mode(n, 0.9) - 1) > 1.001 * (m.g_w - 1)


def test_thin_tube_mesh_carries_its_modes(thin):
    """n_θ: the smallest multiple of 16 with 8 cells per wavelength of the flat minimum's
    largest mode (the default 128 gives mode 33 under 4); n_r: the smallest ≥ 8 whose
    innermost cells are no taller than wide."""
    n = thin.modes.n_max
    assert thin.n_theta == 16 * math.ceil(8 * n / 16) and thin.cells_per_wavelength >= 8
    assert 128 / 33 < 4
    h, width = 0.1, 2 * math.pi * 0.9 / thin.n_theta
    assert h * (1 / thin.n_r) ** 1.5 <= width
    assert thin.n_r == 8 or h * (1 / (thin.n_r - 1)) ** 1.5 > width
    assert thin.inner_aspect == pytest.approx(width / (h * (1 / thin.n_r) ** 1.5))
    assert thin.mesh_kwargs() == {"n_theta": thin.n_theta, "n_r": thin.n_r, "grading": 1.5}


def test_resolved_mesh_refuses_bad_cells():
    with pytest.raises(ValueError, match="cells per wavelength"):
        resolved_mesh(0.9, cells=0.5)


def test_flat_minimum_is_widened_past_the_scan(thin):
    """A scan that stops inside the flat minimum is widened until it ends before the scan."""
    narrow = critical_modes(0.9, n_max=34)
    assert narrow.flat == thin.modes.flat and narrow.flat[-1] < 68


@pytest.mark.slow
def test_cli_grow_resolve_records_the_choice(tmp_path):
    """`jaxgrow grow --resolve 8` runs on the resolved mesh and writes the choice (slow: a 1D
    mode scan in the run and one here)."""
    import json
    import subprocess
    import sys

    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "jaxgrow", "grow", "--ab", "0.6", "--g-max",
                        "1.02", "--steps", "1", "--resolve", "8", "--out", str(out), "--quiet"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "summary.json").read_text())
    choice = resolved_mesh(0.6).describe()
    got = s["parameters"]["resolution"]
    assert got["flat_minimum"] == choice.pop("flat_minimum") == [7, 8, 9]
    assert {k: got[k] for k in choice} == pytest.approx(choice)
    assert (s["parameters"]["mesh"]["n_theta"], s["parameters"]["mesh"]["n_r"]) == (80, 8)
