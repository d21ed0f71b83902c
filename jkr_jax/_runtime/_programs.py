"""Compiled programs kept across processes: the command line's warm start.

JAX's persistent compilation cache spares a new process XLA's work, not JAX's: before
it can look a program up, the process traces the function and lowers it to StableHLO,
because the cache's key is the lowered module: for the fit's solve, a large part of a
warm ``jkr-jax demo`` (``benchmarks/compile.py``).  `stored` keeps the
compiled executable itself (`jax.experimental.serialize_executable`) in a folder,
under a key computed without tracing anything: the function's name, its static
settings, the structure, shapes and dtypes of its array arguments, the versions of
JAX, jaxlib and of the libraries traced into the program, the x64 and promotion
settings, ``XLA_FLAGS``, the backend, this machine's CPU and a digest of this
package's source.  A process that finds the key loads the executable and runs it.

The store is off unless `keep_compiled_programs` names a folder; the command line keeps it in
``programs/`` of its compilation cache (``~/.cache/jkr_jax``; ``JKR_JAX_CACHE=off``
turns both off).  Files are written atomically; one that cannot be read is compiled
again and replaced; writing one removes those of other versions of the package.  A
call the store cannot serve exactly (under a JAX transformation, with settings whose
``repr`` is not stable across processes, such as a callback) is the plain
`fast_jit` call.  Stored are only executables XLA compiled in this process
(one JAX's persistent cache supplied lacks kernels once serialised again) whose host
calls are LAPACK's and BLAS's: a loaded executable finds those through jaxlib's LAPACK
table, which this module fills before loading (JAX fills it while lowering, which a
loaded program skips).  Like JAX's own cache, the folder must hold only files this
package wrote: loading an executable runs its code.
"""

import contextlib
import dataclasses
import functools
import hashlib
import json
import os
import pathlib
import platform
import re
import typing

import equinox as eqx
import jax

from .._files._atomic import write_atomically
from ._xla import compiler_options, fast_jit

_MAGIC = b"jkr_jax compiled program 1\n"
_FOLDER: list[pathlib.Path | None] = [None]
_LOADED: dict = {}  # key -> jax.stages.Compiled, for this process
# the libraries whose code is traced into the stored programs
_TRACED = ("jax", "jaxlib", "equinox", "optax", "lineax", "optimistix", "numpy")
_HOST_CALLS = re.compile(r'custom_call_target="([^"]+)"')


def keep_compiled_programs(folder: str | os.PathLike | None) -> None:
    """Keep the fit's compiled programs in ``folder``, for later processes.

    A new Python process (a restarted notebook kernel, a script run again) then loads
    the compiled `fit` (its solve, the band Jacobians) and the rheometer fit's programs
    instead of tracing and compiling them again: with JAX's persistent compilation
    cache alone it still traces and lowers them.  The command line keeps them in
    ``programs/`` of its cache (``~/.cache/jkr_jax``).  Results are those of the plain
    compiled call; a call under a JAX transformation or with a ``callback`` does not use
    the folder.

    Parameters
    ----------
    folder
        Created on first write; it must hold only files this package wrote (loading a
        compiled program runs its code, as with JAX's own cache).  Files of other
        versions of the package are removed when one is written.  ``None`` switches
        the store off (the default).
    """
    _FOLDER[0] = None if folder is None else pathlib.Path(folder)
    _LOADED.clear()


def folder() -> pathlib.Path | None:
    return _FOLDER[0]


@functools.cache
def source_digest() -> str:
    """SHA-256 of this package's Python source (paths and contents)."""
    root = pathlib.Path(__file__).parent
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.cache
def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    out = {}
    for name in _TRACED:
        with contextlib.suppress(PackageNotFoundError):
            out[name] = version(name)
    return out


@functools.cache
def _cpu() -> str:
    """This machine's CPU (XLA compiles for the host's instruction set)."""
    parts = [platform.machine(), platform.processor()]
    with contextlib.suppress(OSError):
        text = pathlib.Path("/proc/cpuinfo").read_text()
        for field in ("model name", "flags", "Features"):
            found = re.search(rf"^{field}\s*:\s*(.*)$", text, re.MULTILINE)
            if found:
                parts.append(found.group(1))
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()


def program_key(name: str, static, treedef, leaves) -> str:
    """The store's key of ``name`` with these static settings and array leaves."""
    backend = jax.devices()[0].client
    parts = {
        "name": name,
        "static": repr(static),
        "tree": str(treedef),
        "avals": [(tuple(x.shape), str(x.dtype), bool(x.weak_type)) for x in leaves],
        "versions": _versions(),
        "x64": bool(jax.config.jax_enable_x64),
        "promotion": str(jax.config.jax_numpy_dtype_promotion),
        "precision": str(jax.config.jax_default_matmul_precision),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compiler_options": compiler_options(),
        "backend": [backend.platform, backend.platform_version, len(jax.devices())],
        "cpu": _cpu(),
        "source": source_digest(),
    }
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()


def skeleton(cls):
    """An instance of the `eqx.Module` class ``cls`` with 0 for every array field
    (nested modules built alike): the tree structure of its instances, known
    without tracing anything."""
    hints = typing.get_type_hints(cls)

    def part(field):
        kind = hints.get(field.name)
        nested = isinstance(kind, type) and issubclass(kind, eqx.Module)
        return skeleton(kind) if nested else 0

    return cls(**{f.name: part(f) for f in dataclasses.fields(cls) if f.init})


def _version_stamp() -> str:
    """The package version's part of a file name (its source digest, shortened)."""
    return hashlib.sha256(source_digest().encode()).hexdigest()[:12]


def _prune(place: pathlib.Path) -> None:
    """Remove the programs of other versions of the package (they are never read:
    each edit or upgrade would otherwise leave a few MB behind)."""
    stamp = _version_stamp()
    for path in place.glob("*.jaxexe"):
        if path.name.split("-")[1:2] != [stamp]:
            with contextlib.suppress(OSError):
                path.unlink()


def _trees(n_in: int, n_out: int):
    return jax.tree.structure(((0,) * n_in, {})), jax.tree.structure((0,) * n_out)


@functools.cache
def _lapack_ready() -> bool:
    """Fill jaxlib's LAPACK table (from scipy), which JAX does on first lowering a
    linear-algebra operation: a loaded executable calls into it without that.  False
    where this JAX has no such hook: the store is then off (a loaded program would
    crash)."""
    try:
        from jax._src.lax import linalg

        linalg.initialize_lapack()
    except Exception:
        return False
    return True


def _load(path: pathlib.Path, n_in: int, n_out: int):
    """The stored executable at ``path``, or None (none there, or not one of ours)."""
    from jax.experimental import serialize_executable

    try:
        data = path.read_bytes()
    except OSError:
        return None
    try:
        if not data.startswith(_MAGIC):
            raise ValueError("not a program of this store")
        header, blob = data[len(_MAGIC) :].split(b"\n", 1)
        if json.loads(header) != {"inputs": n_in, "outputs": n_out}:
            raise ValueError("another program's shape")
        return serialize_executable.deserialize_and_load(blob, *_trees(n_in, n_out))
    except Exception:  # truncated or foreign: compile again (and store, if possible)
        with contextlib.suppress(OSError):
            path.unlink()
        return None


@functools.cache
def _count_cache_hits() -> None:
    def listen(event, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":
            _HITS[0] += 1

    jax.monitoring.register_event_listener(listen)


_HITS = [0]  # hits of JAX's persistent cache in this process


def _compile(fn, static, treedef, leaves, out_tree, path: pathlib.Path):
    """Compile ``fn`` over the flattened arguments; store it if it can be stored.

    An executable JAX's persistent cache supplied is run but not stored: serialised
    again it lacks some of its kernels (jaxlib 0.10: "Function ... not found" when
    run).  The program is named after its key, so that JAX's cache holds it only
    where this store lost it (a file removed, or a folder it cannot write).
    """
    from jax.experimental import serialize_executable

    traced = []

    def flat(*xs):
        out = fn(*eqx.combine(jax.tree.unflatten(treedef, xs), static))
        out_leaves, structure = jax.tree.flatten(out)
        traced.append(structure)
        return tuple(out_leaves)

    flat.__name__ = flat.__qualname__ = f"stored_{path.stem.replace('-', '_')}"
    _count_cache_hits()
    hits = _HITS[0]
    compiled = jax.jit(flat).lower(*leaves).compile(compiler_options())
    if traced[0] != out_tree:
        raise TypeError(f"{fn.__name__} returned {traced[0]}, not {out_tree}")
    calls = set(_HOST_CALLS.findall(compiled.as_text()))
    if _HITS[0] == hits and all(c.startswith(("lapack_", "blas_")) for c in calls):
        with contextlib.suppress(Exception):  # read-only or full folder: run unstored
            blob, _, _ = serialize_executable.serialize(compiled)
            header = json.dumps({"inputs": len(leaves), "outputs": out_tree.num_leaves})
            path.parent.mkdir(parents=True, exist_ok=True)
            write_atomically(path, _MAGIC + header.encode() + b"\n" + blob, force=True)
            _prune(path.parent)
    return compiled


def stored(name: str, out):
    """`fast_jit` whose compiled programs are kept in the store (if any).

    ``out()`` returns a stand-in of the function's output with its tree structure
    (`skeleton` of an output Module, a tuple of zeros): the output is rebuilt from
    it, and a traced output of another structure is an error, never a misread.
    """

    def wrap(fn):
        jitted = fast_jit(fn)
        out_structure = functools.cache(lambda: jax.tree.structure(out()))  # fixed per fn

        @functools.wraps(fn)
        def call(*args):
            place = folder()
            if place is None or not _lapack_ready():
                return jitted(*args)
            dynamic, static = eqx.partition(args, eqx.is_array)
            leaves, treedef = jax.tree.flatten(dynamic)
            if " at 0x" in repr(static) or any(isinstance(x, jax.core.Tracer) for x in leaves):
                return jitted(*args)  # a callback or a transformation: not storable
            leaves = [jax.numpy.asarray(x) for x in leaves]
            out_tree = out_structure()
            key = program_key(name, static, treedef, leaves)
            compiled = _LOADED.get(key)
            if compiled is None:
                path = place / f"{name}-{_version_stamp()}-{key[:24]}.jaxexe"
                compiled = _load(path, len(leaves), out_tree.num_leaves)
                if compiled is None:
                    compiled = _compile(fn, static, treedef, leaves, out_tree, path)
                _LOADED[key] = compiled
            return jax.tree.unflatten(out_tree, compiled(*leaves))

        return call

    return wrap
