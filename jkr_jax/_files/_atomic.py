"""Atomic writes: a temporary file beside the target, then a rename; an `OutputSet`
stages a job's files so that they appear together or not at all.  Nothing is
overwritten unless ``force``."""

from __future__ import annotations

import contextlib
import contextvars
import os
import tempfile

_ACTIVE_SET = contextvars.ContextVar("jkr_jax_output_set", default=None)


def _check_target(path, force):
    """Refuse, before any work, an output that cannot or must not be written."""
    if path.endswith(("/", os.sep)) or os.path.isdir(path):
        raise IsADirectoryError(f"{path} is a folder; give a file name (e.g. {path}/result.json)")
    if os.path.exists(path) and not os.path.isfile(path):  # /dev/null, a pipe, a socket
        raise FileExistsError(
            f"{path} is not a regular file (a device or a pipe); give a file name to write"
        )
    if os.path.exists(path) and not force:
        raise FileExistsError(f"{path} exists; pass --force (force=True) to overwrite it")
    directory = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(directory):
        raise FileNotFoundError(f"cannot write {path}: folder {directory} does not exist")
    return directory


def _temporary(directory, name):
    """A new empty file beside the target (same file system: renames are atomic)."""
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".jkr-jax.tmp")
    except OSError as error:
        raise PermissionError(
            f"cannot write to folder {directory}: {error.strerror or error}"
        ) from None
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; a new file gets the usual mode
    return fd, tmp


def _write_temporary(path, content):
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = _temporary(directory, os.path.basename(path))
    try:
        with os.fdopen(fd, "wb" if isinstance(content, bytes) else "w", encoding=None) as f:
            f.write(content)
    except BaseException:
        _remove(tmp)
        raise
    return tmp


def _remove(path):
    with contextlib.suppress(OSError):
        os.unlink(path)


def write_atomically(path, content: str | bytes, *, force: bool = False) -> None:
    """Write ``content`` to ``path`` atomically; refuse to overwrite unless ``force``.

    Inside an `OutputSet` that names ``path`` the file is staged instead, and appears
    with the set's other files when the set closes without error.
    """
    path = os.fspath(path)
    active = _ACTIVE_SET.get()
    if active is not None and os.path.abspath(path) in active.targets:
        active.stage(path, content)
        return
    _check_target(path, force)
    tmp = _write_temporary(path, content)
    try:
        os.replace(tmp, path)
    except BaseException:
        _remove(tmp)
        raise


class OutputSet:
    """The files of one job: they appear together, or not at all.

    ``with OutputSet(paths, force=...)``: every path is checked first (not a folder,
    its folder exists and is writable, and it does not exist unless ``force``);
    inside the block `write_atomically` (so every writer of `jkr_jax.io` and
    `jkr_jax.plot`) stages these paths in temporary files beside them.  On a clean
    exit the staged files replace the targets (files they replace are kept aside
    until all are in place, and put back if any rename fails); on an error or an
    interrupt the temporaries are deleted and nothing the user had is touched.
    ``folder``: created for the set when the block starts (not before: an error or an
    interrupt before it leaves nothing behind), removed again if it stays empty.  Two
    paths naming one file are refused (``--out s.png`` for a table and its plot).
    """

    def __init__(self, paths, *, force: bool = False, folder=None):
        self.force = force
        self.folder = None if folder is None else os.fspath(folder)
        self._made_folder = self._pending_folder = False
        if self.folder is not None and not os.path.isdir(self.folder):
            if os.path.exists(self.folder):
                raise NotADirectoryError(f"{self.folder} exists and is not a folder")
            parent = os.path.dirname(os.path.abspath(self.folder))
            if not os.path.isdir(parent):
                raise FileNotFoundError(f"cannot create {self.folder}: {parent} does not exist")
            self._pending_folder = True
        self.paths = [os.fspath(p) for p in paths]
        self.targets = {}
        for p in self.paths:
            if os.path.abspath(p) in self.targets:
                raise ValueError(
                    f"{p} would be written twice: two outputs of this job have that name "
                    "(a table named .png?); give the output another name"
                )
            self.targets[os.path.abspath(p)] = p
        self._staged = {}  # absolute target -> temporary
        pending = os.path.abspath(self.folder) if self._pending_folder else None
        folders = set()
        for path in self.paths:
            directory = os.path.dirname(os.path.abspath(path))
            if directory == pending:  # inside the folder still to make: its parent is probed
                folders.add(os.path.dirname(pending))
            else:
                folders.add(_check_target(path, force))
        for directory in folders:  # writable? (a real file: os.access lies for root)
            fd, probe = _temporary(directory, "probe")
            os.close(fd)
            _remove(probe)

    def stage(self, path, content):
        target = os.path.abspath(path)
        if target in self._staged:
            _remove(self._staged.pop(target))
        self._staged[target] = _write_temporary(path, content)

    def __enter__(self):
        if self._pending_folder and not os.path.isdir(self.folder):
            os.makedirs(self.folder)
            self._made_folder = True
        self._token = _ACTIVE_SET.set(self)
        return self

    def __exit__(self, kind, error, traceback):
        _ACTIVE_SET.reset(self._token)
        if kind is None:
            try:
                self._commit()
            except BaseException:
                self._discard()
                raise
        else:
            self._discard()
        return False

    def _commit(self):
        for target in self._staged:  # nothing may have appeared meanwhile
            if os.path.exists(target) and not self.force:
                raise FileExistsError(
                    f"{self.targets[target]} exists; pass --force to overwrite it"
                )
        kept, placed = {}, []
        try:
            for target in self._staged:
                if os.path.exists(target):
                    fd, aside = _temporary(os.path.dirname(target), os.path.basename(target))
                    os.close(fd)
                    os.replace(target, aside)
                    kept[target] = aside
            for target, tmp in self._staged.items():
                os.replace(tmp, target)
                placed.append(target)
        except BaseException:
            for target in placed:
                _remove(target)
            for target, aside in kept.items():
                with contextlib.suppress(OSError):
                    os.replace(aside, target)
            raise
        for aside in kept.values():
            _remove(aside)
        self._staged = {}

    def _discard(self):
        for tmp in self._staged.values():
            _remove(tmp)
        self._staged = {}
        self._cleanup_folder()

    def _cleanup_folder(self):
        if self._made_folder:
            with contextlib.suppress(OSError):
                os.rmdir(self.folder)  # only if still empty
