"""The reduced ring model of detachment (jaxgrow.elastica) against its closed forms, finite
differences and the classical buckling pressure of a ring."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxgrow import elastica as el
from jaxgrow import theory


def test_ring_of_tube_maps_the_attached_tube():
    ring = el.ring_of_tube(0.9, 1.1)
    a = float(theory.inner_radius(1.1, 0.9))
    assert ring.thickness == pytest.approx(0.11)
    assert ring.natural_length == pytest.approx(2 * np.pi * 1.1 * 0.95)
    assert ring.confinement == pytest.approx((1 + a) / 2)       # the attached midline
    assert ring.bending == pytest.approx(4 * 0.11 ** 3 / 12)
    with pytest.raises(ValueError, match="closes the lumen"):
        el.ring_of_tube(0.6, 1.3)
    with pytest.raises(ValueError, match="at least 1"):
        el.ring_of_tube(0.9, 0.9)


def test_attached_energy_converges_to_the_closed_form_as_n_squared():
    ring = el.ring_of_tube(0.9, 1.05)
    err = []
    for n in (64, 128):
        st = el.attached_state(n, ring)
        assert st.converged, st.message
        err.append(st.energy / ring.attached_energy() - 1)
    assert 0 < err[1] < 5e-3
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.05)       # second order in 1/N


def test_energy_gradient_matches_central_differences():
    ring = el.ring_of_tube(0.85, 1.1)
    rng = np.random.default_rng(0)
    x = el.lobe_nodes(32, ring) * (1 + 0.002 * rng.standard_normal((32, 1)))  # wall active
    x = jnp.asarray(x)
    grad = jax.grad(el.ring_energy)(x, ring)
    d = jnp.asarray(rng.standard_normal(x.shape))
    h = 1e-6
    fd = (el.ring_energy(x + h * d, ring) - el.ring_energy(x - h * d, ring)) / (2 * h)
    assert float(jnp.sum(grad * d)) == pytest.approx(float(fd), rel=1e-6)


def _lowest_eigenvalue(ring, n, p):
    st = el.solve_ring(el.circle_nodes(n, ring.natural_length / (2 * np.pi)), ring,
                       pressure=p, wall=False)
    assert st.converged, st.message
    f = lambda y: el.ring_energy(y.reshape(n, 2), ring, p, wall=False)  # noqa: E731
    h = np.asarray(jax.hessian(f)(jnp.asarray(st.x.reshape(-1))))
    shift = np.zeros(2 * n)
    shift[0::2] = 1 / np.sqrt(n)                 # the free translation along x, lifted away
    w = np.linalg.eigvalsh(h + np.max(np.abs(h)) * np.outer(shift, shift))
    return w[0], float(np.mean(np.linalg.norm(st.x, axis=1)))


def test_a_free_ring_buckles_at_the_classical_pressure():
    """A thin free ring under external pressure p loses stability to its n = 2 mode at
    p_c = 3D/R³ (Lévy; the extensibility correction is O(D/(K R²)) = O((t/R)²))."""
    ring = el.Ring(natural_length=2 * np.pi, thickness=0.02, confinement=10.0)
    p_c = 3 * ring.bending
    lo, hi = 0.95 * p_c, 1.05 * p_c
    assert _lowest_eigenvalue(ring, 96, lo)[0] > 0 > _lowest_eigenvalue(ring, 96, hi)[0]
    for _ in range(8):                                  # bisect the sign change: 4e-4 p_c
        mid = 0.5 * (lo + hi)
        w, radius = _lowest_eigenvalue(ring, 96, mid)
        lo, hi = (mid, hi) if w > 0 else (lo, mid)
    assert 0.5 * (lo + hi) == pytest.approx(3 * ring.bending / radius ** 3, rel=2e-3)


def test_tube_built_on_the_attached_ring_is_the_attached_closed_form():
    """tube_displacement on the circle ρ puts every node of the mesh at its closed-form
    attached radius and keeps its angle (linear interpolation of a polygon: to O(N⁻²))."""
    from jaxgrow.mesh import annulus_mesh

    ab, g = 0.9, 1.1
    ring = el.ring_of_tube(ab, g)
    mesh = annulus_mesh(ab, 32, 4)
    nodes = np.asarray(mesh.nodes)
    x = nodes + el.tube_displacement(nodes, el.circle_nodes(512, ring.confinement), ab,
                                     g).reshape(-1, 2)
    r_closed = theory.deformed_radius(np.linalg.norm(nodes, axis=1), g, ab)
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), np.minimum(r_closed, 1 - 1e-7),
                               atol=2e-5)
    angle = lambda p: np.arctan2(p[:, 1], p[:, 0])  # noqa: E731
    np.testing.assert_allclose(np.cos(angle(x) - angle(nodes)), 1.0, atol=1e-12)


def test_tube_built_on_a_lobe_is_an_admissible_finite_element_state():
    """The seed of ``jaxgrow onset --kind detach --from-ring``: the ring's lobe built onto a
    64×8 mesh has no inverted triangle, no node outside the wall and no self-crossing
    (the package's independent checker), and its lumen is the ring's offset inward by half
    the wall: Steiner's formula for a parallel curve, A_in = A_mid − P d + π d²."""
    from jaxgrow.check import check_mesh_state
    from jaxgrow.mesh import annulus_mesh

    ab, g = 0.9, 1.2
    ring = el.ring_of_tube(ab, g)
    lobe = el.solve_ring(el.lobe_nodes(128, ring), ring)
    assert lobe.converged and lobe.lobe_depth > 1.0, lobe.message
    mesh = annulus_mesh(ab, 128, 8)
    y = el.tube_displacement(mesh.nodes, lobe.x, ab, g)
    assert check_mesh_state(mesh, y, 1.0).valid

    def area(p):
        return 0.5 * np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1])

    inner = np.asarray(mesh.nodes)[mesh.inner_nodes] + y.reshape(-1, 2)[mesh.inner_nodes]
    d = ring.confinement - float(theory.inner_radius(g, ab))
    perimeter = np.sum(np.linalg.norm(np.roll(lobe.x, -1, axis=0) - lobe.x, axis=1))
    steiner = area(lobe.x) - perimeter * d + np.pi * d ** 2
    assert area(inner) == pytest.approx(steiner, rel=0.03)
    assert area(inner) < 0.8 * np.pi * float(theory.inner_radius(g, ab)) ** 2  # a deep lobe


def test_thinnest_tube_branch_is_followed_past_coarse_steps_to_its_fold():
    """A/B = 0.95 with steps of 0.02 from g = 1.3: the step that would pass first contact
    (g = 1) is shortened, and the branch ends at its fold, which agrees with the finite
    elements' fold extrapolated to zero cell size (committed, a second method) within the
    latter's error estimate."""
    import json
    import os

    path = os.path.join(os.path.dirname(__file__), "..", "benchmarks", "results", "onset",
                        "ab0.95_detach_ring_meshes3", "onset.json")
    with open(path) as fh:
        fe = json.load(fh)
    b = el.detached_branch(0.95, 1.3, n=64, dg=0.02)
    assert b.status == "ok", b.message
    assert 1.0 < b.g_fold < 1.02 and b.g_fold < b.g_maxwell
    assert abs(b.g_fold - fe["g_fold"]) <= fe["g_fold_error"]
    assert abs(b.g_maxwell - fe["g_maxwell"]) <= fe["g_maxwell_error"]
