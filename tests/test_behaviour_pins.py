"""Regression pins: two growth paths recorded by the package itself (not physics references),
so that a change of the code's layout that should leave the arithmetic alone is seen to.

- a smooth path: default 128×16 mesh, A/B = 0.6, wall-only tube, g = 1 → 1.15 in steps of 0.01;
- a path through a crease with self-contact: 32×4 mesh, A/B = 0.6, imperfection 0.01 h
  (seed 0), until the crease's flanks touch (the first active inner-surface contact).

Both were recorded with the KLU backend, which they name: past the crease the path follows
round-off, and another backend's (PARDISO's) factorization parts from it there (the test
``test_backends_agree_through_the_crease`` says how far), as does a fresh install of the
packages: the crease pin compares its states to 1e-12 (units of B) up to the crease and,
past it, where and why the run stops; the smooth pin compares every state. Rewrite the pins
(only after a change that is meant to alter the arithmetic, and say why in the commit) with

    python tests/test_behaviour_pins.py --write
"""

import pathlib
import sys

import numpy as np
import pytest

DATA = pathlib.Path(__file__).parent / "data"


def smooth_path():
    import jaxgrow as jg

    return jg.ConfinedTube(jg.annulus_mesh(0.6), linear_solver="klu").grow(1.15, dg=0.01)


def crease_path(linear_solver="klu"):
    import jaxgrow as jg
    from jaxgrow.contact_tube import ContactTube

    mesh = jg.annulus_mesh(0.6, 32, 4).with_imperfection(0.01, seed=0)
    tube = ContactTube(mesh, linear_solver=linear_solver)

    def stop(path):
        return "lumen contact" if path.extra["active_inner_contacts"][-1] > 0 else None

    path = tube.grow(1.6, dg=0.01, stop=stop)
    return path, tube.events(path)


def _save(name, path):
    np.savez_compressed(DATA / f"behaviour_{name}.npz", g=np.asarray(path.g),
                        u=np.stack(path.u), status=path.status, message=path.message)


def _check(name, path):
    pin = np.load(DATA / f"behaviour_{name}.npz")
    assert path.status == str(pin["status"]) and path.message == str(pin["message"])
    np.testing.assert_array_equal(np.asarray(path.g), pin["g"])
    np.testing.assert_allclose(np.stack(path.u), pin["u"], rtol=0, atol=1e-12)


def test_smooth_path_is_unchanged():
    _check("smooth_ab0.6_128x16", smooth_path())


def test_path_through_a_crease_is_unchanged():
    """Up to the crease (g ≤ 1.17) every state agrees with the pin to 1e-12. Past it the
    path follows round-off, which a fresh install of the packages changes too (measured:
    states within 3e-15 of the pin to g = 1.17, then 1.5e-7 at 1.18 and 5e-3 B at 1.19), so
    there the pin holds what does not move with the last bits: the run still stops when the
    flanks touch, within one step of the pin's stop, after a crease."""
    path, (events, phase) = crease_path()
    pin = np.load(DATA / "behaviour_crease_ab0.6_32x4.npz")
    assert path.status == str(pin["status"]) and path.message == str(pin["message"])
    smooth = [i for i, g in enumerate(pin["g"]) if g < 1.175]
    assert len(smooth) == 18
    np.testing.assert_array_equal(np.asarray(path.g)[smooth], pin["g"][smooth])
    np.testing.assert_allclose(np.stack(path.u)[smooth], pin["u"][smooth], rtol=0, atol=1e-12)
    assert abs(path.g[-1] - pin["g"][-1]) <= 0.0100001
    # the pin does go through the crease: the fold comes before the flanks touch
    assert events["crease"] is not None and events["crease"] < events["crease_contact"]
    assert phase == "crease"


@pytest.mark.slow
@pytest.mark.skipif(not (sys.platform == "linux" and __import__("platform").machine() == "x86_64"),
                    reason="PARDISO runs on x86-64 Linux")
def test_backends_agree_through_the_crease():
    """The same crease path with PARDISO's LDLᵀ (a second factorization): the same states to
    round-off up to the crease (g ≤ 1.17, measured ≤ 2e-15), the same crease event (1.19) and
    phase; past it the paths part (measured 4e-8 at 1.18, then 0.003-0.1 B), and the flanks
    touch one step later (1.25 instead of 1.24)."""
    klu, (ev_k, ph_k) = crease_path("klu")
    par, (ev_p, ph_p) = crease_path("pardiso")
    smooth = [i for i, g in enumerate(klu.g) if g < 1.175]
    assert max(float(np.abs(klu.u[i] - par.u[i]).max()) for i in smooth) < 1e-12
    assert ev_p["crease"] == ev_k["crease"] and ph_p == ph_k == "crease"
    assert abs(ev_p["crease_contact"] - ev_k["crease_contact"]) <= 0.0100001


if __name__ == "__main__" and "--write" in sys.argv:
    import jax

    jax.config.update("jax_enable_x64", True)
    _save("smooth_ab0.6_128x16", smooth_path())
    p, ev = crease_path()
    print(ev)
    _save("crease_ab0.6_32x4", p)
elif __name__ == "__main__":
    pytest.main([__file__])
