"""Tests of jaxgrow.solvers.psd: the projection against NumPy, and no thread-pool hang."""

import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrow.solvers.psd import project_psd, project_psd_blocks, translation_complement


def _numpy_psd(a):
    w, v = np.linalg.eigh(0.5 * (a + a.T))
    return (v * np.maximum(w, 0.0)) @ v.T


def test_projection_matches_numpy_and_is_nearest():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(20, 6, 6))
    b = rng.normal(size=(7, 2, 2))
    pa, pb = project_psd_blocks(jnp.asarray(a), jnp.asarray(b))
    for blk, proj in ((a, pa), (b, pb)):
        ref = np.stack([_numpy_psd(m) for m in blk])
        np.testing.assert_allclose(np.asarray(proj), ref, atol=1e-12)
        assert np.linalg.eigvalsh(np.asarray(proj)).min() > -1e-12
    # a PSD block is a fixed point
    spd = a[0] @ a[0].T
    np.testing.assert_allclose(np.asarray(project_psd(jnp.asarray(spd))), spd, rtol=1e-12, atol=1e-12)


def _translation_free(rng, n):
    """(n, 6, 6) symmetric indefinite blocks that vanish on the rigid translations of 3
    points in 2D, built without the basis under test (Gram–Schmidt against the kernel)."""
    t = np.zeros((6, 2))
    t[0::2, 0] = t[1::2, 1] = 1.0
    p = np.eye(6) - t @ np.linalg.pinv(t)  # orthogonal projector off the translations
    a = rng.normal(size=(n, 6, 6))
    return p @ (a + np.swapaxes(a, 1, 2)) @ p


def test_translation_complement_is_an_orthonormal_basis_off_the_translations():
    q = translation_complement(3)
    assert q.shape == (6, 4)
    np.testing.assert_allclose(q.T @ q, np.eye(4), atol=1e-14)
    t = np.zeros((6, 2))
    t[0::2, 0] = t[1::2, 1] = 1.0
    assert np.abs(t.T @ q).max() < 1e-14
    assert translation_complement(4, 2).shape == (8, 6)


def test_reduced_basis_gives_the_full_projection():
    rng = np.random.default_rng(1)
    a = _translation_free(rng, 50)
    b = rng.normal(size=(9, 2, 2))
    q = translation_complement(3)
    pa, pb = project_psd_blocks(jnp.asarray(a), jnp.asarray(b), bases=(q, None))
    np.testing.assert_allclose(np.asarray(pa), np.stack([_numpy_psd(m) for m in a]), atol=1e-12)
    np.testing.assert_allclose(np.asarray(pb), np.stack([_numpy_psd(m) for m in b]), atol=1e-12)


def test_reduced_basis_on_element_hessians_of_a_grown_tube():
    # the element blocks of the energy itself vanish on translations to roundoff
    import jaxgrow as jg
    from jaxgrow.model import TRIANGLE_BASIS
    jax.config.update("jax_enable_x64", True)
    mesh = jg.annulus_mesh(0.6, 16, 3)
    tube = jg.ConfinedTube(mesh)
    y = 0.02 * np.random.default_rng(2).normal(size=2 * mesh.n_nodes)
    h_el, h_wall = tube.hessian_blocks(jnp.asarray(y), tube.params, tube.growth(1.3))
    assert np.linalg.eigvalsh(np.asarray(h_el)).min() < 0  # indefinite: a real projection
    full = project_psd_blocks(h_el, h_wall)
    reduced = project_psd_blocks(h_el, h_wall, bases=(TRIANGLE_BASIS, None))
    for f, r in zip(full, reduced):
        scale = float(jnp.max(jnp.abs(f)))
        assert float(jnp.max(jnp.abs(f - r))) <= 1e-12 * scale


def test_compaction_projects_the_nonzero_blocks_and_falls_back_beyond_its_capacity():
    rng = np.random.default_rng(4)
    q = translation_complement(3)
    el = _translation_free(rng, 30)
    for n_nonzero in (5, 12):  # capacity 8: fits, then overflows
        pairs = np.zeros((40, 6, 6))
        where = rng.choice(40, n_nonzero, replace=False)
        pairs[where] = _translation_free(rng, n_nonzero)
        pe, pp = jax.jit(lambda e, p: project_psd_blocks(e, p, bases=(q, q), compact=(None, 8)))(
            jnp.asarray(el), jnp.asarray(pairs))
        np.testing.assert_allclose(np.asarray(pe), np.stack([_numpy_psd(m) for m in el]),
                                   atol=1e-12)
        np.testing.assert_allclose(np.asarray(pp), np.stack([_numpy_psd(m) for m in pairs]),
                                   atol=1e-12)
        assert np.abs(np.asarray(pp)[np.setdiff1d(np.arange(40), where)]).max() == 0.0


_HANG_SCRIPT = textwrap.dedent("""
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from jaxgrow.solvers.psd import project_psd_blocks, translation_complement
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    groups = [jax.random.normal(k, (2000, 6, 6)) for k in keys[:2]]
    groups.append(jax.random.normal(keys[2], (500, 2, 2)))
    q = translation_complement(3)
    groups[1] = groups[1].at[100:].set(0.0)  # few non-zero pair blocks: the compacted branch
    def body(s):
        *blocks, i = s
        return (*[0.5 * b for b in project_psd_blocks(*blocks)], i + 1)
    def body_reduced(s):  # the compacted form: a lax.cond between two single eigh calls
        *blocks, i = s
        out = project_psd_blocks(*blocks, bases=(q, q, None), compact=(None, 200, None))
        return (*[0.5 * b for b in out], i + 1)
    for f in (body, body_reduced):
        run = jax.jit(lambda *b: jax.lax.while_loop(lambda s: s[-1] < 20, f, (*b, 0)))
        out = run(*groups)
        print(float(sum(jnp.sum(o) for o in out[:-1])))
""")


def test_projection_inside_while_loop_does_not_hang():
    """Three groups projected in a while loop: separate eigh calls deadlock XLA's CPU pool
    on a 2-core machine (0 % CPU, forever); the single batched call must finish, and so
    must the compacted form (its lax.cond runs one of two single calls)."""
    proc = subprocess.run([sys.executable, "-c", _HANG_SCRIPT], capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 2 and all(np.isfinite(float(v)) for v in lines)
