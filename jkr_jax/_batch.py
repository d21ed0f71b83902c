"""`fit_many`: fit a batch of specimens at once, sharded over the JAX devices.

Every specimen is checked and prepared exactly as `fit` does; the problems are
padded to a common number of points (padded points carry zero weight) and of
modes, stacked, and solved by one ``vmap`` of the same compiled solver.  The
specimen axis is sharded over ``devices`` (default: all of ``jax.devices()``) with
``jax.sharding``, so a batch spreads over the cores of a host started with
``XLA_FLAGS=--xla_force_host_platform_device_count=N``, over accelerators, or
over the processes of a multi-host run.
"""

import dataclasses
import functools
import math
from collections.abc import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from . import _inverse as inv
from ._fit import TOP_DEFAULTS, FitResult, fit_options, prepare, rescaled
from ._inverse import issue_warnings, solve_scaled
from ._inverse._knobs import Optimiser, SpectrumGrid
from ._reduce import AdhesionData
from ._runtime._arrays import x64
from ._runtime._checks import show
from ._runtime._xla import fast_jit

_PER_SPECIMEN = ("sigma", "eps_inf", "sigma0", "E_inf", "w_init", "k_init", "tau")


def _shard_map(f, mesh, spec):
    if hasattr(jax, "shard_map"):
        return jax.shard_map(f, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)
    from jax.experimental.shard_map import shard_map  # older JAX

    return shard_map(f, mesh=mesh, in_specs=spec, out_specs=spec, check_rep=False)


@functools.lru_cache(maxsize=16)
def _batch_solver(mesh: Mesh, batch_size: int):
    """Each device solves its shard of specimens, ``batch_size`` at a time (vmapped).

    ``lax.map`` with ``batch_size = 1`` runs the specimens of a shard one after
    another: on CPUs this beats a ``vmap`` of the whole shard, whose nested while
    loops run every lane for as long as the slowest one needs.  Larger batch
    sizes suit accelerators.
    """
    spec = PartitionSpec("specimen")

    @fast_jit
    def solve(problem: inv.Problem, cfg: inv.FitConfig):
        def per_shard(shard):
            size = None if batch_size == 1 else batch_size  # None: a plain scan, no vmap
            return jax.lax.map(lambda p: inv.solve(p, cfg), shard, batch_size=size)

        return _shard_map(per_shard, mesh, spec)(problem)

    return solve


def _unpack(i, dataset):
    if isinstance(dataset, AdhesionData):
        return dataset.velocity, dataset.G, dataset.contact, None
    if isinstance(dataset, (tuple, list)) and len(dataset) in (3, 4):
        V, G, contact, *sigma = dataset
        return V, G, contact, (sigma[0] if sigma else None)
    raise TypeError(
        f"datasets[{i}] must be an AdhesionData or a tuple (V, G, contact[, sigma]), "
        f"got {type(dataset).__name__}"
    )


def _per_specimen(name, value, n):
    """A keyword given once for all specimens, or as a sequence of n values."""
    if name in ("sigma", "tau") or value is None or np.ndim(value) == 0:
        return [value] * n
    if len(value) != n:
        raise ValueError(f"{name} has {len(value)} entries but there are {n} datasets")
    return list(value)


def fit_many(
    datasets: Sequence,
    *,
    devices: Sequence[jax.Device] | None = None,
    batch_size: int = 1,
    grid: SpectrumGrid | None = None,
    optimiser: Optimiser | None = None,
    **options,
) -> list[FitResult]:
    """Fit many specimens in one batched, sharded solve.

    Parameters
    ----------
    datasets
        A sequence of `AdhesionData` (from `reduce_jkr`/`reduce_peel`) or tuples
        ``(V, G, contact)`` / ``(V, G, contact, sigma)``.  Either every dataset has
        an uncertainty or none has.
    devices
        Devices to shard the specimen axis over (default ``jax.devices()``).  The
        batch is padded with repeats of its last specimen to a multiple of their
        number.
    batch_size
        Specimens each device solves at once with ``vmap`` (default 1: one after
        another, the fastest on CPUs, where a vmapped while loop runs every lane as
        long as its slowest; raise it on accelerators).
    grid, optimiser
        As `fit` (``Optimiser(w_init=..., k_init=...)`` may hold one value per dataset).
    **options
        `fit`'s other keywords (``sigma``, ``eps_inf``, ``sigma0``, ``E_inf``, ``lam``,
        ``lam_grid``, ``ridge``, ``bins_per_decade``, ``zone``); ``eps_inf``,
        ``sigma0`` and ``E_inf`` may also be sequences, one value per dataset.  The
        knob objects' keywords still work for one release, with a DeprecationWarning.

    Returns
    -------
    list of FitResult
        One per dataset, in order, each exactly what `fit` would give on the same
        data and grid (``n_modes`` is made common to the batch: the largest any
        specimen's window needs, unless given).
    """
    if options.pop("rheology", None) is not None:
        raise ValueError("fit_many does not take rheometer data; fit each specimen with fit")
    top = {k: options.pop(k) for k in list(options) if k in TOP_DEFAULTS}
    opts = fit_options("fit_many", top, grid, optimiser, None, options)
    datasets = list(datasets)
    if not datasets:
        raise ValueError("datasets is empty")
    n = len(datasets)
    unpacked = [_unpack(i, d) for i, d in enumerate(datasets)]
    if len({s is None for *_, s in unpacked}) > 1:
        raise ValueError("give an uncertainty for every dataset or for none")
    opts["callback"] = None  # no progress reports from a batch
    per = {k: _per_specimen(k, opts.pop(k), n) for k in _PER_SPECIMEN}

    def prepared_all(n_modes):
        out = []
        for i, (V, G, contact, sigma) in enumerate(unpacked):
            kw = {k: v[i] for k, v in per.items()}
            if sigma is not None:
                kw["sigma"] = sigma
            try:
                out.append(prepare(V, G, contact, **kw, **{**opts, "n_modes": n_modes}))
            except ValueError as err:
                raise ValueError(f"datasets[{i}]: {err}") from None
        return out

    prepared = prepared_all(opts.pop("n_modes"))
    sizes = {p.problem.log_tau.shape[0] for p in prepared}
    if len(sizes) > 1:
        prepared = prepared_all(max(sizes))
    cfgs = [p.cfg for p in prepared]
    if len({c.length for c in cfgs}) > 1:
        raise ValueError("all datasets must use the same kind of length scale (eps_inf or sigma0)")
    cfg = dataclasses.replace(
        cfgs[0], receding=any(c.receding for c in cfgs), growing=any(c.growing for c in cfgs)
    )
    if not isinstance(batch_size, int) or batch_size < 1:
        raise ValueError(f"batch_size must be a positive integer, got {show(batch_size)}")
    devices = list(jax.devices() if devices is None else devices)
    mesh = Mesh(np.array(devices), ("specimen",))
    total = math.ceil(n / len(devices)) * len(devices)
    n_points = max(p.problem.log_V.shape[0] for p in prepared)
    with x64():
        problems = [inv.pad_points(p.problem, n_points) for p in prepared]
        problems += [problems[-1]] * (total - n)
        stacked = jax.tree.map(lambda *xs: jnp.stack(xs), *problems)
        stacked = jax.device_put(stacked, NamedSharding(mesh, PartitionSpec("specimen")))
        stacked, solutions = solve_scaled(_batch_solver(mesh, batch_size), stacked, cfg)
        results = []
        for i, p in enumerate(prepared):
            take = functools.partial(lambda x, j: x[j], j=i)
            solution = jax.tree.map(take, solutions)
            problem = jax.tree.map(take, stacked)
            results.append(FitResult(solution, problem, cfg, p.data, rescaled(p, problem)))
    for result in results:
        issue_warnings(result)
    return results
