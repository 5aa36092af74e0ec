"""Layered tubes: interface-fitted meshes, per-element moduli and growth, FE against the
layered closed form, and the CLI's layer options."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from jaxgrow import theory
from jaxgrow.layers import Layers
from jaxgrow.mesh import annulus_mesh

AB = 0.6


def test_mesh_puts_a_node_ring_on_each_interface():
    layers = Layers.inner_layer(AB, 0.2, 10.0)
    mesh = annulus_mesh(AB, 32, 8, interfaces=layers.radii)
    R = mesh.layer_radii()
    (j,) = mesh.interface_rings
    assert R[j] == pytest.approx(layers.radii[0], abs=1e-15)
    assert np.all(np.diff(R) > 0) and R[0] == AB and R[-1] == 1.0
    ring_r = np.linalg.norm(mesh.nodes[j * 32:(j + 1) * 32], axis=1)
    assert np.max(np.abs(ring_r - layers.radii[0])) < 1e-14
    # no element straddles the interface: every element lies on one side of it
    r_el = np.linalg.norm(mesh.nodes[mesh.triangles], axis=2)
    inner = mesh.material_layer() == 0
    assert np.all(r_el[inner] <= layers.radii[0] + 1e-14)
    assert np.all(r_el[~inner] >= layers.radii[0] - 1e-14)
    stiff, share = layers.element_values(mesh)
    assert set(np.unique(stiff)) == {1.0, 10.0} and np.all(share == 1.0)


def test_mesh_without_interfaces_is_unchanged():
    a, b = annulus_mesh(AB, 32, 8), annulus_mesh(AB, 32, 8, interfaces=())
    assert np.array_equal(a.nodes, b.nodes) and b.interface_rings == () and b.ring_radii is None


@pytest.mark.parametrize("interfaces, n_r, match", [
    ((0.55,), 4, "inside"), ((1.0,), 4, "inside"), ((0.7, 0.65), 4, "increasing"),
    ((0.61, 0.62, 0.63), 3, "cannot give")])
def test_mesh_refuses_bad_interfaces(interfaces, n_r, match):
    with pytest.raises(ValueError, match=match):
        annulus_mesh(AB, 32, n_r, interfaces=interfaces)


def test_thin_layers_get_their_minimum_of_cells():
    """T = 0.02: the nearest graded ring is the first; the layer still gets 4 cells (and so
    does a layer between two close interfaces)."""
    mesh = annulus_mesh(AB, 32, 16, interfaces=(0.608, 0.7))
    layer = mesh.material_layer()
    counts = [len(set(mesh.element_layer[layer == i])) for i in range(3)]
    assert counts == [4, 4, 8] or (min(counts) >= 4 and sum(counts) == 16)
    assert np.all(mesh.element_areas() > 0)


def test_layers_need_a_fitted_mesh():
    from jaxgrow.model import ConfinedTube

    with pytest.raises(ValueError, match="interfaces"):
        ConfinedTube(annulus_mesh(AB, 32, 4), layers=Layers.inner_layer(AB, 0.3, 2.0))


@pytest.fixture(scope="module")
def x64():
    import jax

    jax.config.update("jax_enable_x64", True)


def _grow(mesh, layers, g=1.15):
    from jaxgrow.model import ConfinedTube

    tube = ConfinedTube(mesh, layers=layers)
    path = tube.grow(g, dg=0.05)
    assert path.status == "converged"
    return tube, np.asarray(path.u[-1])


def test_equal_moduli_on_the_same_mesh_equal_the_single_layer_tube(x64):
    layers = Layers.inner_layer(AB, 0.3, 1.0)
    mesh = annulus_mesh(AB, 32, 4, interfaces=layers.radii)
    _, u_layered = _grow(mesh, layers)
    _, u_single = _grow(mesh, None)
    assert np.max(np.abs(u_layered - u_single)) < 1e-12


@pytest.mark.parametrize("grow", ["both", "inner"])
def test_fe_inner_radius_against_the_layered_closed_form(x64, grow):
    """A/B 0.6, T = 0.2, M = 10, g = 1.15 on 64×8 (benchmarks/layered.py also runs 128×16)."""
    layers = Layers.inner_layer(AB, 0.2, 10.0, grow)
    mesh = annulus_mesh(AB, 64, 8, interfaces=layers.radii)
    tube, u = _grow(mesh, layers)
    a_fe = np.mean(np.linalg.norm((mesh.nodes + u)[mesh.inner_nodes], axis=1))
    exact = theory.layered_state(1.15, AB, layers)
    assert abs(a_fe / exact.a - 1) < 3e-3
    # the contact pressure: the FE hoop-averaged σrr of the outer element ring against −p_c
    rings = tube.ring_averages(u.ravel(), growth=tube.growth(1.15))
    assert rings["sigma_rr"][-1] == pytest.approx(exact.sigma_rr(float(np.mean(
        mesh.layer_radii()[-2:]))), rel=3e-2)


def _cli(*args, tmp=None):
    return subprocess.run([sys.executable, "-m", "jaxgrow", *args], capture_output=True,
                          text=True, timeout=300)


@pytest.mark.parametrize("cmd, bad, match", [
    ("grow", ["--inner-layer", "0"], "--inner-layer"),
    ("grow", ["--inner-layer", "1"], "--inner-layer"),
    ("grow", ["--inner-layer", "0.3", "--mu-ratio", "0"], "--mu-ratio"),
    ("grow", ["--inner-layer", "0.3", "--mu-ratio", "-2"], "--mu-ratio"),
    ("grow", ["--grow", "inner"], "--inner-layer"),
    ("stability", ["--inner-layer", "1.5"], "--inner-layer"),
    ("theory", ["--mu-ratio", "3"], "--inner-layer")])
def test_cli_refuses_bad_layer_options(tmp_path, cmd, bad, match):
    out = tmp_path / "out"
    extra = {"grow": ["--g-max", "1.1", "--out", str(out)], "stability": ["--ode-only"],
             "theory": []}[cmd]
    res = _cli(cmd, "--ab", "0.6", *bad, *extra)
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if "Warning" not in ln and ln.strip()]
    assert len(lines) == 1 and match in lines[0]
    assert not out.exists()




def test_cli_theory_layered_json():
    res = _cli("theory", "--ab", "0.6", "--inner-layer", "0.2", "--mu-ratio", "10", "--grow",
               "inner", "--g", "1.15", "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    st = theory.layered_state(1.15, 0.6, Layers.inner_layer(0.6, 0.2, 10.0, "inner"))
    assert d["inner_radius"] == pytest.approx(st.a, rel=1e-12)
    assert d["sigma_rr_outer"] == pytest.approx(-st.pressure, rel=1e-12)
    assert d["layers"]["growth_share"] == [1.0, 0.0]


def test_cli_theory_elastic_confinement_json():
    res = _cli("theory", "--ab", "0.6", "--confinement", "elastic", "--mu-confinement", "1",
               "--confinement-outer", "4", "--g", "1.15", "--json")
    assert res.returncode == 0, res.stderr
    d = json.loads(res.stdout)
    st = theory.layered_state(1.15, 0.6, None, mu_confinement=1.0, confinement_outer=4.0)
    assert d["inner_radius"] == pytest.approx(st.a, rel=1e-12) and d["outer_radius"] > 1.0
    bad = _cli("theory", "--ab", "0.6", "--confinement", "elastic", "--mu-confinement", "1",
               "--confinement-outer", "1")
    assert bad.returncode == 2 and "--confinement-outer" in bad.stderr


def test_cli_grow_layered_summary(tmp_path):
    out = tmp_path / "run"
    res = _cli("grow", "--ab", "0.6", "--inner-layer", "0.2", "--mu-ratio", "10", "--grow",
               "inner", "--g-max", "1.1", "--steps", "2", "--n-theta", "32", "--n-r", "4",
               "--out", str(out), "--quiet")
    assert res.returncode == 0, res.stderr
    s = json.loads((out / "summary.json").read_text())
    layers = Layers.inner_layer(0.6, 0.2, 10.0, "inner")
    assert s["parameters"]["layers"] == layers.describe()
    assert s["theory"]["g_close"] == pytest.approx(theory.layered_critical_g(0.6, layers)["g_close"])
    assert s["inner_radius_theory"][-1] == pytest.approx(theory.layered_state(1.1, 0.6, layers).a)
    assert abs(s["inner_radius"][-1] / s["inner_radius_theory"][-1] - 1) < 3e-3
    assert os.path.exists(out / "final.vtu")
