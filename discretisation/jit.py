"""Compiled kernels: the one ``jit`` decorator of this project and its on-disk cache.

Every compiled function of :mod:`discretisation` and :mod:`bcre_mol` (stencils,
limiters, laws, cell loops) is a plain Python function of floats, ints, tuples and
arrays, decorated with :func:`jit`: numba compiles it on first use and caches the
machine code on disk, so a later process loads it in milliseconds.  With
``NUMBA_DISABLE_JIT=1`` the same functions run as ordinary Python (the reference path
of the tests).

Cache freshness.  numba checks a cached function against its *own* source file only,
so a kernel would survive an edit of a law it calls (in another file).  Here every
cached function is stamped with one hash over all the source files listed in
:data:`KERNEL_SOURCES`: an edit of any of them recompiles every kernel.  The cache lives
in ``NUMBA_CACHE_DIR`` when that is set, else in the packages' ``__pycache__`` folders
(or numba's user-wide cache folder when those are not writable).

:func:`announce_compilation` prints one line on stderr before the first compilation of
an installation ("compiling ... once"), decided by a marker file next to the cache.
"""
from __future__ import annotations

import hashlib
import os
import sys
from pathlib import Path

import numba

__all__ = ["jit", "KERNEL_SOURCES", "kernel_stamp", "announce_compilation",
           "mark_compiled"]

_HERE = Path(__file__).resolve().parent
_ROOT = _HERE.parent

#: the files whose functions are compiled (relative to the folder holding the packages);
#: a test checks that every module using :func:`jit` is listed
KERNEL_SOURCES = (
    "discretisation/jit.py",
    "discretisation/ghost.py",
    "discretisation/stencils.py",
    "discretisation/reconstruction.py",
    "bcre_mol/parameters.py",
    "bcre_mol/exchange.py",
    "bcre_mol/velocity.py",
    "bcre_mol/kernels.py",
    "bcre_mol/surface_kernels.py",
    "bcre_mol/capture.py",
    "bcre_mol/mixture_kernels.py",
)

_STAMP: str | None = None


def kernel_stamp() -> str:
    """A hash of every file of :data:`KERNEL_SOURCES` and of numba's version."""
    global _STAMP
    if _STAMP is None:
        h = hashlib.sha256(numba.__version__.encode())
        for rel in KERNEL_SOURCES:
            path = _ROOT / rel
            h.update(rel.encode())
            h.update(path.read_bytes() if path.exists() else b"")
        _STAMP = h.hexdigest()[:20]
    return _STAMP


def _ours(py_file: str) -> bool:
    try:
        rel = Path(py_file).resolve().relative_to(_ROOT).as_posix()
    except ValueError:
        return False
    return rel in KERNEL_SOURCES


def _install_locators() -> bool:
    """Put cache locators with the package-wide stamp in front of numba's own."""
    try:
        from numba.core import caching
    except ImportError:  # pragma: no cover - a numba without the caching module
        return False
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    provided = [getattr(caching, name, None) for name in
                ("UserProvidedCacheLocator", "_UserProvidedCacheLocator")]
    bases = [getattr(caching, name, None) for name in
             ("InTreeCacheLocator", "_InTreeCacheLocator")]
    wide = [getattr(caching, name, None) for name in
            ("UserWideCacheLocator", "_UserWideCacheLocator")]
    in_tree = next((b for b in bases if b is not None), None)
    user_wide = next((b for b in wide if b is not None), None)
    user_dir = next((b for b in provided if b is not None), None)
    if impl is None or in_tree is None or user_wide is None:  # pragma: no cover
        return False

    def stamped(base):
        class Locator(base):
            def get_source_stamp(self):
                return kernel_stamp()

            @classmethod
            def from_function(cls, py_func, py_file):
                if not _ours(py_file):
                    return None
                return super().from_function(py_func, py_file)

        Locator.__name__ = Locator.__qualname__ = f"BcreMol{base.__name__.lstrip('_')}"
        return Locator

    classes = impl._locator_classes
    if not any(getattr(c, "__name__", "").startswith("BcreMol") for c in classes):
        ours = [stamped(in_tree), stamped(user_wide)]
        if user_dir is not None:        # NUMBA_CACHE_DIR, when set, comes first
            ours.insert(0, stamped(user_dir))
        impl._locator_classes = ours + list(classes)
    return True


_install_locators()


def jit(fn=None, **options):
    """``numba.njit`` with this project's settings: cached on disk, ``nogil``, numpy's
    error model (``x / 0`` is ``inf``, no exception checks in the loops) and inlined
    into its callers at numba's level (``inline="always"``: a law or stencil called in
    a cell loop then costs what its arithmetic costs; measured 5.6 instead of ~40 ns per
    cell for the right-hand side).  Entry points called from Python (the loops
    themselves) pass ``inline="never"``."""
    opts = dict(cache=True, nogil=True, error_model="numpy")
    opts.update(options)
    if fn is None:
        return lambda f: numba.njit(**opts)(f)
    return numba.njit(**opts)(fn)


def _marker() -> Path | None:
    folders = [_HERE / "__pycache__",
               Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "bcre-mol"]
    if numba.config.CACHE_DIR:          # NUMBA_CACHE_DIR: the cache and its marker there
        folders.insert(0, Path(numba.config.CACHE_DIR) / "bcre-mol")
    for folder in folders:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            if os.access(folder, os.W_OK):
                return folder / f"kernels-{kernel_stamp()}.compiled"
        except OSError:
            continue
    return None


_ANNOUNCED = False


def announce_compilation(what: str = "bcre-mol's compiled kernels") -> None:
    """Print one line on stderr if the kernels of this installation were never compiled
    (once per process; nothing under ``NUMBA_DISABLE_JIT``)."""
    global _ANNOUNCED
    if _ANNOUNCED or numba.config.DISABLE_JIT:
        return
    _ANNOUNCED = True
    marker = _marker()
    if marker is not None and not marker.exists():
        print(f"bcre-mol: compiling {what} (first run of this installation; cached "
              f"for later runs)", file=sys.stderr, flush=True)


def mark_compiled() -> None:
    """Record that the kernels are in the cache (see :func:`announce_compilation`)."""
    marker = _marker()
    if marker is not None and not marker.exists():
        try:
            marker.touch()
        except OSError:  # pragma: no cover - a read-only cache folder
            pass
