"""Chebyshev interpolation: host matrices (float64) and the Clenshaw sum.

Shared by the tabulated functionals (`jkr_jax._table`) and the Dugdale kernels
(`jkr_jax._zone`): values at the first-kind nodes ``x_j = cos(π (j + ½)/n)`` map to
coefficients by one matrix product, and ``Σ_m a_m T_m(x)`` is evaluated by Clenshaw's
recurrence along the last axis.
"""

import jax.numpy as jnp
import numpy as np


def chebyshev_matrices(order: int):
    """Host float64: nodes ``x_j`` (first kind) and ``C`` with coefficients ``a = f @ C``."""
    j = np.arange(order)
    x = np.cos(np.pi * (j + 0.5) / order)
    C = (2.0 / order) * np.cos(np.outer(np.pi * (j + 0.5) / order, np.arange(order)))
    C[:, 0] *= 0.5
    return x, C


def derivative_matrix(order: int):
    """``D`` with ``a' = a @ D``: coefficients of d/dx of a Chebyshev series."""
    D = np.zeros((order, order))
    for m in range(1, order):  # T_m' = m (2 Σ_{j<m, m-j odd} T_j), halved for j = 0
        for jj in range(m - 1, -1, -2):
            D[m, jj] = 2.0 * m * (0.5 if jj == 0 else 1.0)
    return D


def clenshaw(a, x):
    """``Σ_m a_m T_m(x)`` along the last axis of ``a``."""
    order = a.shape[-1]
    b1 = jnp.zeros_like(x)
    b2 = jnp.zeros_like(x)
    for m in range(order - 1, 0, -1):
        b1, b2 = 2.0 * x * b1 - b2 + a[..., m], b1
    return x * b1 - b2 + a[..., 0]
