"""A machine cache of ``predict``'s prepared source (``fgcore.transfer.pipeline.prepare_source``).

Preparing a category's source (dense inference of its NSGF, the start test of those grasps in the
simulator, its primitive centres) takes 1-2 s and gives the same arrays for the same bundle,
settings and code, so every ``funcgrasp predict`` process after the first on a machine reads them
from ``$FUNCGRASP_CACHE/source/<key>.npz`` (the decompositions' cache folder) instead. The key
is the sha256 of the bundle files the source is made from (their bytes), the settings, the seed,
every ``fgcore`` source file and the versions of the numerical packages (a code or library
change never reads a stale entry; entries are per machine, as outputs differ across CPU families). Entries carry a
content hash (as cached decompositions do); one that fails it is computed and written again.
"""

from __future__ import annotations

import hashlib
import io
import logging
from importlib import metadata
from pathlib import Path
from typing import Callable

import numpy as np

from fgcore.sim.decompose import _digest_ok, write_with_digest
from fgcore.sim.hand import cache_dir

log = logging.getLogger(__name__)

FIELDS = ("centres", "T", "width")
"""The ``Source`` fields ``prepare_source`` computes (the rest are loaded from the bundle)."""

_CODE: str | None = None


PACKAGES = ("numpy", "scipy", "torch", "trimesh", "open3d-cpu", "open3d", "pybullet", "coacd")
"""Installed packages whose versions are part of the key (a missing one counts as its absence)."""


def code_digest() -> str:
    """sha256 over the path and bytes of every ``.py`` file of the ``fgcore`` package (sorted) and
    the installed versions of ``PACKAGES``."""
    global _CODE
    if _CODE is None:
        root = Path(__file__).resolve().parents[1]
        h = hashlib.sha256()
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
        for name in PACKAGES:
            try:
                h.update(f"{name}=={metadata.version(name)}\0".encode())
            except metadata.PackageNotFoundError:
                h.update(f"{name} absent\0".encode())
        _CODE = h.hexdigest()
    return _CODE


def source_key(files: dict[str, Path], *settings: object) -> str:
    """Cache key of a prepared source: the bytes of ``files`` (name -> path, in name order),
    ``repr(settings)`` and ``code_digest()``."""
    h = hashlib.sha256(code_digest().encode())
    for name, path in sorted(files.items()):
        h.update(name.encode() + b"\0" + Path(path).read_bytes() + b"\0")
    h.update(repr(settings).encode())
    return h.hexdigest()


def entry_path(key: str) -> Path:
    return cache_dir() / "source" / f"{key}.npz"


def cached_source(key: str) -> Callable:
    """``prepared(compute, assemble)`` for ``fgcore.transfer.run._load_source``: with a valid
    entry for ``key``, ``assemble(**its FIELDS)``; otherwise ``compute()``, whose ``FIELDS`` are
    then stored under ``key`` (atomically, with their content hash)."""

    def prepared(compute: Callable, assemble: Callable):
        path = entry_path(key)
        if path.is_file() and _digest_ok(path):
            try:
                with np.load(path) as z:
                    arrays = {k: z[k] for k in FIELDS}
                return assemble(**arrays)
            except (OSError, ValueError, KeyError) as exc:
                log.warning("%s: unreadable prepared source (%s), preparing it again", path, exc)
        source = compute()
        buf = io.BytesIO()
        np.savez(buf, **{k: np.asarray(getattr(source, k)) for k in FIELDS})
        write_with_digest(path, buf.getvalue())
        return source

    return prepared
