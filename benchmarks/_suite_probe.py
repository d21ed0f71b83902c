"""pytest plugin of `suite.py`: what each test spends tracing, lowering and compiling.

Loaded in every pytest-xdist worker (``-p _suite_probe`` with this folder on
``PYTHONPATH``).  It listens to JAX's own compile events (`jax.monitoring`: the
durations JAX records for each program it traces, lowers to StableHLO and hands to
XLA, and the persistent cache's hits), so it changes nothing a test sees: no log
records, no flags.  Each pytest process writes one JSON file to
``$JKR_JAX_SUITE_PROBE``: the number of workers and, per test, its wall time (setup,
call and teardown) and, per program name, counts and seconds.  Work in other
processes (notebook kernels, command-line subprocesses, benchmark scripts a test
starts) is only in the test's wall time.
"""

import collections
import json
import os
import time

import pytest

_EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower",
    "/jax/core/compile/backend_compile_duration": "xla",
}
_HIT = "/jax/compilation_cache/cache_hits"
_FIELDS = ("trace_n", "trace_s", "lower_n", "lower_s", "xla_n", "xla_s", "hits", "hit_s")

_current = ["(collection)"]
_hit_pending = [False]  # the next backend event is a persistent-cache read, not XLA
_programs: dict = collections.defaultdict(lambda: collections.defaultdict(lambda: [0, 0.0] * 4))
_durations: dict = {}


def _on_duration(event, duration, **kwargs):
    kind = _EVENTS.get(event)
    if kind is None:
        return
    name = str(kwargs.get("fun_name", "?"))
    for prefix in ("jit(", "pjit("):  # lowering and XLA name the program jit(f)
        if name.startswith(prefix) and name.endswith(")"):
            name = name[len(prefix) : -1]
    row = _programs[_current[0]][name]
    if kind == "xla" and _hit_pending[0]:
        _hit_pending[0] = False
        kind = "hit"
    i = ("trace", "lower", "xla", "hit").index(kind)
    row[2 * i] += 1
    row[2 * i + 1] += float(duration)


def _on_event(event, **kwargs):
    if event == _HIT:
        _hit_pending[0] = True


def pytest_configure(config):
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    _current[0] = item.nodeid
    t0 = time.perf_counter()
    yield
    _durations[item.nodeid] = _durations.get(item.nodeid, 0.0) + time.perf_counter() - t0
    _current[0] = "(between tests)"


def pytest_unconfigure(config):
    folder = os.environ.get("JKR_JAX_SUITE_PROBE")
    if not folder:
        return
    tests = {
        test: {
            "wall_s": _durations.get(test, 0.0),
            "programs": {name: dict(zip(_FIELDS, row)) for name, row in programs.items()},
        }
        for test, programs in _programs.items()
    }
    for test, wall in _durations.items():
        tests.setdefault(test, {"wall_s": wall, "programs": {}})
    worker = os.environ.get("PYTEST_XDIST_WORKER", "main")
    path = os.path.join(folder, f"{worker}-{os.getpid()}.json")
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    with open(path + ".tmp", "w") as handle:
        json.dump({"workers": workers, "tests": tests}, handle)
    os.replace(path + ".tmp", path)
