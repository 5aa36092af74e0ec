"""The memory estimate and its checks (jaxgrow.resources) through the public API."""

from __future__ import annotations

import json
import os

import pytest

import jaxgrow as jg
from jaxgrow import resources as rs

HERE = os.path.dirname(os.path.abspath(__file__))


def test_the_estimate_bounds_the_measured_peaks():
    """Every peak resident memory measured with KLU (benchmarks/results/memory.json) and with
    PARDISO (memory_pardiso.json) lies below the estimate (margin included), and the estimate
    exceeds it by less than 2.5× above 100k unknowns (where the per-unknown term dominates)."""
    runs = []
    for name in ("memory.json", "memory_pardiso.json"):
        with open(os.path.join(HERE, "..", "benchmarks", "results", name)) as fh:
            runs += json.load(fh)["runs"]
    assert len(runs) >= 12
    for r in runs:
        est = rs.estimate_bytes(r["n_dofs"], r["self_contact"])
        assert r["peak_rss_bytes"] < est, r
        if r["n_dofs"] > 100_000:
            assert est < 2.5 * r["peak_rss_bytes"], r


@pytest.mark.parametrize("text, value", [("8G", 8 * 2**30), ("512M", 512 * 2**20),
                                         ("1.5e9", 1.5e9), ("8GiB", 8 * 2**30), ("64k", 65536)])
def test_memory_sizes_parse(text, value):
    assert rs.parse_bytes(text) == value


@pytest.mark.parametrize("text", ["", "G", "-1G", "lots"])
def test_bad_memory_sizes_are_refused(text):
    with pytest.raises(ValueError):
        rs.parse_bytes(text)


def test_the_limit_variable_caps_what_is_available():
    assert rs.available_bytes({rs.LIMIT_VARIABLE: "1G"}) == 2**30
    with pytest.raises(ValueError, match=rs.LIMIT_VARIABLE):
        rs.available_bytes({rs.LIMIT_VARIABLE: "plenty"})


def test_a_tube_too_large_for_the_memory_is_refused_before_compiling(monkeypatch):
    """The API's check: ConfinedTube on a mesh whose estimate exceeds the limit raises a
    ValueError naming the mesh and both sizes."""
    mesh = jg.annulus_mesh(0.6, 64, 8)
    monkeypatch.setenv(rs.LIMIT_VARIABLE, "100M")
    with pytest.raises(ValueError, match=r"mesh: 1152 degrees of freedom need about .* "
                                         r"this machine has 100 MiB available"):
        jg.ConfinedTube(mesh)
    monkeypatch.delenv(rs.LIMIT_VARIABLE)
    assert jg.ConfinedTube(mesh).mesh.n_dofs == 1152


def test_a_mesh_beyond_the_node_limit_is_refused_before_it_is_made():
    from jaxgrow.mesh import MAX_NODES

    with pytest.raises(ValueError, match="MAX_NODES"):
        jg.annulus_mesh(0.6, 100000, 10000)
    assert 100000 * 10001 > MAX_NODES
