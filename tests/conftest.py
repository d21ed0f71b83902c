import os

import jax
import jax.numpy as jnp
import pytest

# Tests run in float64 *and* float32; x64 must be on for float64 to exist. Strict
# promotion catches any silent float32 -> float64 mixing inside the library.
jax.config.update("jax_enable_x64", True)
jax.config.update("jax_numpy_dtype_promotion", "strict")
# The command line keeps a compilation cache in ~/.cache/jkr_jax; tests leave it alone.
os.environ["JKR_JAX_CACHE"] = "off"


@pytest.fixture(params=[jnp.float64, jnp.float32], ids=["f64", "f32"])
def dtype(request):
    return request.param


def tolerance(dtype, f64, f32):
    return f64 if jnp.dtype(dtype) == jnp.float64 else f32
