"""Compiled kernels: the one ``jit`` decorator of this project and its on-disk cache.

Every compiled function of :mod:`bcre_mol.discretisation` and :mod:`bcre_mol` (stencils,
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

Loading is lazy: a function is read from the cache (or compiled) when it is first
called, so a run loads only the kernels its config uses.  Inside :func:`compile_notice`
a compilation (a function that is not in the cache: the first run of an installation,
or of a variant no earlier run used) says so in one line on stderr before it starts.
A :class:`CompileClock` adds up the seconds such compilations take, so that a run can
keep them out of its integration's wall time.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numba
import numba.core.event

__all__ = ["jit", "KERNEL_SOURCES", "NOTICE_VARIABLE", "KERNELS_VARIABLE", "KERNEL_CHOICES",
           "CompileClock", "kernel_stamp", "compile_notice", "specialised_kernels"]

#: the folder of the package ``bcre_mol`` as it was imported (in a checkout its
#: ``discretisation`` is a link to the repository's folder: not resolved here)
_ROOT = Path(os.path.abspath(__file__)).parent.parent

#: the files whose functions are compiled (relative to the package's folder), and those
#: whose values the compiled code takes as constants (the layouts of the parameters and of
#: the work arrays); a test checks that every module using :func:`jit` is listed
KERNEL_SOURCES = (
    "discretisation/jit.py",
    "discretisation/boundaries.py",
    "discretisation/ghost.py",
    "discretisation/stencils.py",
    "discretisation/reconstruction.py",
    "discretisation/lines.py",
    "discretisation/sparsity.py",
    "discretisation/workspace.py",
    "laws/parameters.py",
    "laws/exchange.py",
    "laws/velocity.py",
    "models/line/kernels.py",
    "models/surface/kernels.py",
    "laws/capture.py",
    "models/mixture/kernels.py",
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


@functools.cache
def _kernel_files(root: Path) -> frozenset[Path]:
    return frozenset((root / rel).resolve() for rel in KERNEL_SOURCES)


def _ours(py_file: str) -> bool:
    """Whether ``py_file`` is one of :data:`KERNEL_SOURCES` (by the file it is, links
    followed)."""
    return Path(py_file).resolve() in _kernel_files(_ROOT)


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


#: the environment variable that chooses the compiled right-hand sides of a line and of a
#: mixture (:func:`specialised_kernels`)
KERNELS_VARIABLE = "BCRE_MOL_KERNELS"
#: its values: ``specialised`` (the default) and ``generic``
KERNEL_CHOICES = ("specialised", "generic")


def specialised_kernels() -> bool:
    """Whether a line or a mixture runs the right-hand side compiled for its own laws and
    stencils (``BCRE_MOL_KERNELS`` unset or ``specialised``: one compilation per
    combination, a few seconds each, the fastest calls) or the generic one
    (``BCRE_MOL_KERNELS=generic``: the same switches read at run time, compiled once for
    every combination, each call 1.3-1.5x the time, the same result bit for bit).  Many
    short runs over many laws (a test suite, a sweep over the exchange laws) compile
    less with the generic one.  Any other value raises :class:`ValueError`, naming the
    variable and the values allowed."""
    value = os.environ.get(KERNELS_VARIABLE, "specialised")
    if value not in KERNEL_CHOICES:
        raise ValueError(f"{KERNELS_VARIABLE}={value!r} in the environment: allowed are "
                         f"'specialised' (the default) and 'generic'")
    return value == "specialised"


class _CompileNotice(numba.core.event.Listener):
    """Says ``line`` on stderr when the first compilation (not a load from the cache)
    starts while it listens."""

    def __init__(self, line: str) -> None:
        self.line = line
        self.said = False

    def on_start(self, event) -> None:
        if not self.said:
            self.said = True
            print(self.line, file=sys.stderr, flush=True)

    def on_end(self, event) -> None:
        pass


@contextlib.contextmanager
def compile_notice(what: str) -> Iterator[None]:
    """Within the block, the first compiled function that is not in the cache makes one
    line appear on stderr, before it compiles: ``bcre-mol: compiling <what> (first use;
    cached for later runs)``.  Loads from the cache say nothing, so a run with every
    kernel it uses cached is silent, and a variant met for the first time (another
    law, scheme or boundary) says so even when others are cached.  numba's
    ``numba:compile`` event marks a compilation (a cache miss); nothing is said under
    ``NUMBA_DISABLE_JIT``, where nothing compiles.  A notice inside another one says
    nothing of its own: one line per block.  ``BCRE_MOL_COMPILE_NOTICE=0`` in the
    environment silences it (logs of batch jobs, test suites that count lines)."""
    if _LISTENING or os.environ.get(NOTICE_VARIABLE, "1") == "0":
        yield                            # inside another notice (that one speaks), or off
        return
    notice = _CompileNotice(f"bcre-mol: compiling {what} (first use; cached for later "
                            f"runs)")
    _LISTENING.append(notice)
    try:
        with numba.core.event.install_listener("numba:compile", notice):
            yield
    finally:
        _LISTENING.remove(notice)


_LISTENING: list[_CompileNotice] = []
#: the environment variable that silences :func:`compile_notice` when it is ``0``
NOTICE_VARIABLE = "BCRE_MOL_COMPILE_NOTICE"


class CompileClock(numba.core.event.Listener):
    """Within ``with CompileClock() as clock:``, ``clock.seconds`` adds up the wall time
    of the compilations (cache misses, numba's ``numba:compile`` event) of the thread that
    entered the block; a compilation inside another one (a callee compiled while its
    caller is typed) is counted once, in the outer one.  Loads from the cache are not
    compilations and count nothing; under ``NUMBA_DISABLE_JIT`` nothing is counted."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._thread = threading.get_ident()
        self._depth = 0
        self._start = 0.0

    def on_start(self, event) -> None:
        """numba's listener hook: a compilation starts (the clock starts at the outer one)."""
        if threading.get_ident() != self._thread:
            return
        if self._depth == 0:
            self._start = time.perf_counter()
        self._depth += 1

    def on_end(self, event) -> None:
        """numba's listener hook: a compilation ends (the outer one adds its wall time)."""
        if threading.get_ident() != self._thread or self._depth == 0:
            return
        self._depth -= 1
        if self._depth == 0:
            self.seconds += time.perf_counter() - self._start

    def __enter__(self) -> "CompileClock":
        self._thread = threading.get_ident()
        numba.core.event.register("numba:compile", self)
        return self

    def __exit__(self, *exc) -> None:
        numba.core.event.unregister("numba:compile", self)
