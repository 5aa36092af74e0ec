"""Test entry point: switch JAX to float64 here (never on import of jaxgrow)."""

import jax

jax.config.update("jax_enable_x64", True)
