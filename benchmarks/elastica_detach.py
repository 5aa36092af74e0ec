"""Detachment of thin tubes in the reduced ring model (jaxgrow.elastica) and in the finite
elements seeded from the ring's lobe; writes ``benchmarks/results/elastica_detach.json``.

    .venv/bin/python benchmarks/elastica_detach.py ring [AB:N ...] # A/B 0.8-0.95, N 64, 128
    .venv/bin/python benchmarks/elastica_detach.py fe AB G NT NR   # FE branch seeded at g = G

``ring``: per A/B the detached branch from g = 1.3 down to its fold, on N = 64 and 128 ring
nodes (and 256 for A/B 0.9), and for A/B 0.9 at N = 128 with a 10x stiffer wall penalty; the fold, the Maxwell g, and at the
Maxwell g the wall's t/ρ and the attached ring's hoop strain 1 − λ_a.
``fe``: the ring's lobe at g = G (N = 256) mapped onto an NT×NR mesh
(:func:`jaxgrow.elastica.tube_displacement`), re-solved there and followed down to its fold
by :func:`jaxgrow.onset.energy_onset` (``start=``), which also gives its Maxwell g against
the attached finite-element branch.
"""
import jax; jax.config.update("jax_enable_x64", True)  # noqa: E702
import json  # noqa: E402
import os  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

from jaxgrow import elastica as el  # noqa: E402
from jaxgrow.io import provenance, write_json  # noqa: E402

OUT = "benchmarks/results/elastica_detach.json"


def load():
    return json.load(open(OUT)) if os.path.exists(OUT) else {"ring": [], "fe": []}


def ring_row(ab, n, wall_stiffness=el.WALL_STIFFNESS):
    t0 = time.time()
    b = el.detached_branch(ab, 1.3, n=n, dg=0.02, fold_tol=1e-4, wall_stiffness=wall_stiffness)
    row = {"ab": ab, "n": n, "wall_stiffness": wall_stiffness, "status": b.status,
           "message": b.message, "g_fold": b.g_fold, "g_maxwell": b.g_maxwell,
           "points": len(b.g), "wall_time_s": round(time.time() - t0, 1)}
    if b.g_maxwell is not None:
        ring = el.ring_of_tube(ab, b.g_maxwell)
        row["thickness_over_rho_at_maxwell"] = ring.thickness / ring.confinement
        row["hoop_strain_at_maxwell"] = 1.0 - ring.attached_stretch
    return row


def fe_row(ab, g0, nt, nr):
    from jaxgrow.mesh import annulus_mesh
    from jaxgrow.onset import energy_onset
    from jaxgrow.transfer import MeshState

    t0 = time.time()
    ring = el.ring_of_tube(ab, g0)
    lobe = el.solve_ring(el.lobe_nodes(256, ring), ring)
    mesh = annulus_mesh(ab, nt, nr)
    start = MeshState.from_mesh(mesh, el.tube_displacement(mesh.nodes, lobe.x, ab, g0), g0)
    res = energy_onset(ab, "detach", 2.05, n_theta=nt, n_r=nr, start=start,
                       progress=lambda m: print(m, file=sys.stderr, flush=True))
    b = res.branch or {}
    return {"ab": ab, "g_start": g0, "n_theta": nt, "n_r": nr, "status": res.status,
            "message": res.message, "g_fold": res.g_fold, "g_maxwell": res.g_maxwell,
            "branch_g": b.get("g"), "branch_energy_new": b.get("energy_new"),
            "branch_energy_old": b.get("energy_old"), "ring_lobe_depth_t": lobe.lobe_depth,
            "wall_time_s": round(time.time() - t0, 1)}


if sys.argv[1] == "ring":
    cases = [(ab, n, el.WALL_STIFFNESS) for ab in (0.8, 0.85, 0.9, 0.95) for n in (64, 128)]
    cases += [(0.9, 256, el.WALL_STIFFNESS), (0.9, 128, 10 * el.WALL_STIFFNESS)]
    if len(sys.argv) > 2:  # AB:N[:WALL_STIFFNESS] ...: these cases only
        cases = [tuple(float(v) for v in c.split(":")) + (el.WALL_STIFFNESS,) for c in sys.argv[2:]]
        cases = [(ab, int(n), kw) for ab, n, kw, *_ in cases]
    for ab, n, kw in cases:
        row = ring_row(ab, n, kw)
        print(json.dumps(row), flush=True)
        data = load()  # merged row by row: a long run keeps what it has finished
        data["ring"] = [r for r in data.get("ring", []) if (r["ab"], r["n"], r["wall_stiffness"])
                        != (ab, n, kw)] + [row]
        data["ring"].sort(key=lambda r: (r["ab"], r["wall_stiffness"], r["n"]))
        data["provenance"] = provenance()
        data["machine"] = "2-core AMD EPYC VM, 24 GB, one thread per run (OMP/MKL_NUM_THREADS=1)"
        write_json(OUT, data)
else:
    ab, g0, nt, nr = float(sys.argv[2]), float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5])
    row = fe_row(ab, g0, nt, nr)
    print(json.dumps({k: v for k, v in row.items() if not k.startswith("branch")}), flush=True)
    data = load()
    data["fe"] = [r for r in data["fe"] if (r["ab"], r["n_theta"], r["n_r"]) != (ab, nt, nr)]
    data["fe"].append(row)
    data["provenance"] = provenance()
    data["machine"] = "2-core AMD EPYC VM, 24 GB, one thread per run (OMP/MKL_NUM_THREADS=1)"
    write_json(OUT, data)
