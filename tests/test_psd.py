"""Tests of jaxgrow.solvers.psd: the projection against NumPy, and no thread-pool hang."""

import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np

from jaxgrow.solvers.psd import project_psd, project_psd_blocks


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


_HANG_SCRIPT = textwrap.dedent("""
    import jax
    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    from jaxgrow.solvers.psd import project_psd_blocks
    keys = jax.random.split(jax.random.PRNGKey(0), 3)
    groups = [jax.random.normal(k, (2000, 6, 6)) for k in keys[:2]]
    groups.append(jax.random.normal(keys[2], (500, 2, 2)))
    def body(s):
        *blocks, i = s
        return (*[0.5 * b for b in project_psd_blocks(*blocks)], i + 1)
    run = jax.jit(lambda *b: jax.lax.while_loop(lambda s: s[-1] < 20, body, (*b, 0)))
    out = run(*groups)
    print(float(sum(jnp.sum(o) for o in out[:-1])))
""")


def test_projection_inside_while_loop_does_not_hang():
    """Three groups projected in a while loop: separate eigh calls deadlock XLA's CPU pool
    on a 2-core machine (0 % CPU, forever); the single batched call must finish."""
    proc = subprocess.run([sys.executable, "-c", _HANG_SCRIPT], capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert np.isfinite(float(proc.stdout.strip().splitlines()[-1]))
