"""Helpers the test files share (fixtures live in ``conftest.py``; test files import
from here, never from ``conftest``)."""

import jax.numpy as jnp


def tolerance(dtype, f64, f32):
    """``f64`` for float64 inputs, else ``f32``: one assertion for both dtypes."""
    return f64 if jnp.dtype(dtype) == jnp.float64 else f32
