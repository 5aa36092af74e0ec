"""Test entry point: switch JAX to float64 here (never on import of jaxgrow).

It also gives the session one on-disk XLA compilation cache, shared by the subprocesses the
tests start (CLI runs, notebooks: they inherit the environment). Most tests build their own
model, and each model's jitted functions are new Python objects, so JAX's in-memory cache
never serves one test's programs to the next; the on-disk cache is keyed by the compiled
program itself, so it does. Compiling is most of what a small test costs on the CPU: a
proximal relaxation on a 32×4 mesh takes ~31 s cold and ~8 s from the cache. Results are the
same either way (the cache stores executables, bit for bit).

The cache is a fresh temporary folder, removed at the end, so every run starts cold, as CI's
clean clone does. Under pytest-xdist (``pytest -n 2``) each worker process runs this file and
keeps its own folder; set JAXGROW_TEST_XLA_CACHE to a folder to keep one between runs instead.
"""

import os
import shutil
import tempfile

_KEEP = os.environ.get("JAXGROW_TEST_XLA_CACHE")
_CACHE = _KEEP or tempfile.mkdtemp(prefix="jaxgrow-test-xla-")
os.environ["JAX_COMPILATION_CACHE_DIR"] = _CACHE
os.environ["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
os.environ["JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES"] = "0"

import jax  # noqa: E402  (after the environment above, which JAX reads on import)

jax.config.update("jax_enable_x64", True)
# the same settings once more through jax.config, in case a plugin imported JAX before this
# file ran (JAX then read the environment too early); the subprocesses get them from the
# environment above
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)


def pytest_unconfigure(config):
    if not _KEEP:
        shutil.rmtree(_CACHE, ignore_errors=True)
