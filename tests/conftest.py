"""Test entry point: switch JAX to float64 here (never on import of jaxgrow).

It also gives the session one on-disk XLA compilation cache, shared by the subprocesses the
tests start (CLI runs, notebooks: they inherit the environment). Most tests build their own
model, and each model's jitted functions are new Python objects, so JAX's in-memory cache
never serves one test's programs to the next; the on-disk cache is keyed by the compiled
program itself, so it does. Compiling is most of what a small test costs on the CPU: a
proximal relaxation on a 32×4 mesh takes ~31 s cold and ~8 s from the cache. Results are the
same either way (the cache stores executables, bit for bit).

The cache is a fresh temporary folder, removed at the end, so every run starts cold, as CI's
clean clone does. Under pytest-xdist (``pytest -n 2``) the workers share it: the controller
makes the folder before it starts them and they inherit its name, so a program one worker
compiled is read by the other (on a 2-core machine ~10 % of a test run's time; measured on
tests/test_cli.py and tests/test_model.py, 240 s with a folder per worker, 220 s shared). Cache
keys then must not depend on the folder's name, so JAX's XLA-side caches, which live inside it
and enter the key, are off (they serve GPU autotuning only). JAX writes an entry without a lock;
an entry read while the other worker is still writing it fails to load, and JAX compiles the
program again with a warning, the same executable. Set JAXGROW_TEST_XLA_CACHE to a folder to keep
the cache between runs instead. ``.ci/run`` does this, so that its three tiers, run one after
another from one clean clone, share what they compiled.

Compiling is also made cheaper: the tests (and the subprocesses they start) run XLA's CPU
backend without its expensive LLVM optimisation passes. On tests/test_energy.py and
tests/test_continuation.py in one process that took 316 s against 392 s (the two runs beside
the same other load). The programs compute the same floating-point operations (no fast-math),
and the behaviour pins, which follow round-off at 1e-12, pass with it; the command line and
the Python API, outside the tests, compile with the full optimisation.

Under pytest-xdist each worker (and every subprocess it starts) runs PARDISO and MKL on one
thread unless MKL_NUM_THREADS is set: two workers with two threads each on a 2-core machine
oversubscribe it (PARDISO's reproducible mode synchronises its threads), and a pair of CLI runs
side by side then takes ~20 % longer than with one thread each. The thread count is part of
PARDISO's reproducibility contract (the same count, the same bits), so a test's numbers are
those of a one-thread run.

Where the test extra is installed, every package of it must be there: a missing one (a wheel
that failed to install) stops the session with a message naming it, instead of turning the
tests that need it into skips.
"""

import os
import platform
import sys
import shutil
import tempfile

import pytest

if os.environ.get("PYTEST_XDIST_WORKER") and "MKL_NUM_THREADS" not in os.environ:
    os.environ["MKL_NUM_THREADS"] = "1"
    os.environ.setdefault("OMP_NUM_THREADS", "1")

_KEEP = os.environ.get("JAXGROW_TEST_XLA_CACHE")
_SESSION = "_JAXGROW_TEST_XLA_SESSION_CACHE"  # set by the controller, read by xdist workers
if _KEEP:
    os.makedirs(_KEEP, exist_ok=True)
    _CACHE, _OWNER = _KEEP, False
elif os.environ.get(_SESSION):
    _CACHE, _OWNER = os.environ[_SESSION], False
else:
    _CACHE, _OWNER = tempfile.mkdtemp(prefix="jaxgrow-test-xla-"), True
    os.environ[_SESSION] = _CACHE
os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "0"
os.environ["JAX_PERSISTENT_CACHE_ENABLE_XLA_CACHES"] = "none"
# compile faster: XLA's CPU backend without its expensive LLVM passes (the programs keep IEEE
# semantics, no fast-math; the behaviour pins, which follow round-off at 1e-12, pass)
_FLAG = "--xla_llvm_disable_expensive_passes=true"
if _FLAG not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " " + _FLAG).strip()

import jax  # noqa: E402  (after the environment above, which JAX reads on import)

jax.config.update("jax_enable_x64", True)
# the same settings once more through jax.config, in case a plugin imported JAX before this
# file ran (JAX then read the environment too early); the subprocesses get them from the
# environment above
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
jax.config.update("jax_persistent_cache_enable_xla_caches", "none")


def pytest_collection_modifyitems(config, items):
    """The longrun tests first, the rest in their order: CI runs the longrun and slow tests in
    one two-worker session (``pytest -m "slow or longrun" -n 2 --dist loadgroup``), where a
    long test started last would leave the other worker idle to its end. Under xdist every
    worker sorts the same list the same way, as xdist requires."""
    items.sort(key=lambda item: item.get_closest_marker("longrun") is None)


def pytest_unconfigure(config):
    if _OWNER:
        shutil.rmtree(_CACHE, ignore_errors=True)


def _missing_test_extra() -> list[str]:
    """The test extra's requirements (``pip install -e '.[test]'``) that this environment does not
    meet, as ``"name (why)"``; [] when the extra is complete or was not installed at all.

    The extra counts as installed when any of its packages other than pytest is present, so a
    checkout tested with a bare ``pip install pytest`` is left alone, while a partial install
    (one wheel that failed, an old environment missing a newer entry) is named here rather than
    turning the tests that need the package into skips. Requirements carry their platform
    markers: mkl is only required on x86-64, where it must also load (PARDISO's library)."""
    from importlib import metadata

    from packaging.requirements import Requirement

    try:
        required = metadata.requires("jaxgrow") or []
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        return []
    reqs = [r for r in map(Requirement, required)
            if r.marker is not None and r.marker.evaluate({"extra": "test"})
            and not r.marker.evaluate({"extra": ""})]
    missing, present = [], []
    for req in reqs:
        try:
            version = metadata.version(req.name)
        except metadata.PackageNotFoundError:
            missing.append(f"{req.name} (not installed)")
            continue
        if req.name != "pytest":
            present.append(req.name)
        if version not in req.specifier:
            missing.append(f"{req.name} (version {version}; the extra needs {req.specifier})")
        for extra in sorted(req.extras):  # e.g. dask[distributed]: what that extra pulls in
            for sub in map(Requirement, metadata.requires(req.name) or []):
                if sub.marker is not None and sub.marker.evaluate({"extra": extra}):
                    try:
                        metadata.version(sub.name)
                    except metadata.PackageNotFoundError:
                        missing.append(f"{sub.name} (not installed; {req.name}[{extra}] needs it)")
    return missing if present else []


def pytest_configure(config):
    missing = _missing_test_extra()
    if missing:
        raise pytest.UsageError(
            "the test extra is installed only in part; missing: " + "; ".join(missing)
            + ". Reinstall it: .venv/bin/pip install -e '.[test]'")
    if platform.machine() == "x86_64" and sys.platform == "linux":
        # the default install brings PARDISO here: a test run without it would skip its tests
        from jaxgrow.solvers.pardiso import mkl_problem

        if mkl_problem():
            raise pytest.UsageError(
                "the default install includes pardiso-mkl-jax on x86-64 Linux, but PARDISO "
                f"does not load ({mkl_problem()}). Reinstall: .venv/bin/pip install -e '.[test]'")
