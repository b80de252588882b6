"""What a run needs before it starts: the memory it will hold, and output paths it can write.

Both checks run before anything is built or integrated, so a run that cannot fit or cannot
save its result is refused at once (:class:`ConfigError`, one line naming the key) instead
of being killed by the operating system, or failing after the whole computation.

Memory (:func:`estimate_memory`) is estimated from the config alone, for ``n`` cells,
``N = 2 n + 3`` states and ``m`` output times, in 8-byte floats:

========================  ======================================================  ========
part                      what                                                    counted
========================  ======================================================  ========
problem                   grid, initial state, ghost-extended copies (4 N)        numpy
evaluation temporaries    local quantities of one right-hand side or diagnostics  numpy
                          call (6 n)
steps                     the solver's result copy and the current state (2 N)    numpy
outputs                   the output array, ``m x N``                             numpy
dataset                   ``v``, ``exchange``, ``h``, ``r`` and one field-sized   numpy
                          temporary (``5 m n``), built at the end and at every
                          checkpoint while the solver still lives
Jacobian                  sparse pattern, values and assembler maps: 40 bytes     numpy
                          per non-zero kept, 128 while they are set up (before
                          the outputs exist; ``sparse`` and ``gmres`` only)
CVODE vectors             BDF history (order 5), weights, corrections, Newton     SUNDIALS
                          and linear-solver work vectors (20 N)
linear solver             ``band``: matrix and saved Jacobian in band storage     SUNDIALS
                          with LU fill room, ``2 (2 ml + mu + 2) N + N``;
                          ``sparse``: two CSC matrices and the LU factors;
                          ``gmres``: Krylov vectors and the sparse LU of the
                          preconditioner
========================  ======================================================  ========

The bandwidths ``ml, mu`` and the number of non-zeros are computed from the structure of
the variant (the reach of its stencils, the ghost kinds of its boundaries) for the
config's number of cells, without building the system (:func:`jacobian_shape_of`).
The per-non-zero bytes were measured (tracemalloc, default example).
The ``numpy`` parts are what :mod:`tracemalloc` sees (the tests compare them with a
measured peak); the SUNDIALS parts are allocated in C (compared with the resident memory
of a run).  A run is refused when the estimate exceeds :data:`MEMORY_FRACTION` of the
available memory: the smallest of ``MemAvailable`` (``/proc/meminfo``, else the free
physical pages), the process's cgroup limit minus its usage, and ``ulimit -v`` minus the
address space in use.  The remaining 10% leave room for the interpreter's own growth,
file buffers and the estimate's error (measured: 0.8 to 1.2 times the peaks, see the
tests).
"""
from __future__ import annotations

import functools
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from bcre_mol.config.schema import Config
from bcre_mol.errors import ConfigError

__all__ = ["MEMORY_FRACTION", "MemoryEstimate", "NETCDF_SUFFIXES", "StateSizes",
           "available_memory", "check_memory", "check_output_path", "check_writable",
           "estimate_memory", "output_count"]

#: a run is refused when its estimate exceeds this fraction of the available memory
MEMORY_FRACTION = 0.9
_FLOAT = 8
_CVODE_VECTORS = 20
_KRYLOV_DIM = 20              # the driver's default krylov_dim for gmres
_BYTES_PER_NONZERO = 40       # pattern, values and maps of the Jacobian assembler (measured)
_BYTES_PER_NONZERO_SETUP = 128   # the same while the pattern is being built (measured)


@dataclass
class MemoryEstimate:
    """The estimated peak memory of a run, part by part (bytes)."""

    cells: int
    outputs: int
    linear_solver: str
    numpy_parts: dict[str, int] = field(default_factory=dict)     # seen by tracemalloc
    native_parts: dict[str, int] = field(default_factory=dict)    # SUNDIALS, in C
    setup_peak: int = 0       # numpy bytes of the Jacobian set-up, before the other parts

    @property
    def traced(self) -> int:
        """The peak of the parts allocated through numpy (what :mod:`tracemalloc`
        reports): the problem, plus the Jacobian set-up or everything else."""
        problem = self.numpy_parts.get("problem", 0)
        return problem + max(self.setup_peak, sum(self.numpy_parts.values()) - problem)

    @property
    def native(self) -> int:
        """The bytes allocated in C (SUNDIALS), which :mod:`tracemalloc` does not see."""
        return sum(self.native_parts.values())

    @property
    def total(self) -> int:
        """The estimated peak: the traced and the native parts."""
        return self.traced + self.native

    @property
    def output_bytes(self) -> int:
        """The parts that grow with the number of output times."""
        return self.numpy_parts.get("outputs", 0) + self.numpy_parts.get("dataset", 0)

    def total_with_outputs(self, outputs: int) -> int:
        """The total with another number of output times (those parts scale with it)."""
        return self.total - self.output_bytes + self.output_bytes * outputs // self.outputs


@dataclass(frozen=True)
class StateSizes:
    """What the estimate needs to know of a variant (its registry entry says it): the
    state's fields per cell and scalar states, the Dataset's arrays per cell and output
    time, and the Jacobian's half-bandwidths and non-zeros on the config's grid."""

    fields: int
    extras: int
    dataset_fields: int
    lower: int
    upper: int
    nnz: int


def output_count(cfg: Config) -> int:
    """The number of output times of ``cfg`` (a list gets the start time and ``t_end``)."""
    outputs = cfg.time.outputs
    return int(outputs) if isinstance(outputs, int) else len(outputs) + 2


def estimate_memory(cfg: Config, sizes: StateSizes, solver: str) -> MemoryEstimate:
    """The peak memory of running ``cfg`` (a variant of :class:`StateSizes` ``sizes``, with
    the linear solver ``solver``), estimated without building it (module doc)."""
    n = cfg.grid.cells
    m = output_count(cfg)
    states = sizes.fields * n + sizes.extras
    lower, upper, nnz = sizes.lower, sizes.upper, sizes.nnz
    vector = states * _FLOAT
    est = MemoryEstimate(cells=n, outputs=m, linear_solver=solver)
    est.numpy_parts = {
        "problem": 4 * vector,
        "evaluation temporaries": 6 * n * _FLOAT,
        "steps": 2 * vector + states,          # + the constraint mask, a byte per state
        "outputs": m * vector,
        "dataset": sizes.dataset_fields * m * n * _FLOAT,
    }
    est.native_parts = {"CVODE vectors": _CVODE_VECTORS * vector}
    if solver == "band":
        est.native_parts["band matrices"] = 2 * (2 * lower + upper + 2) * vector + vector
    else:
        est.numpy_parts["Jacobian"] = _BYTES_PER_NONZERO * nnz
        est.setup_peak = _BYTES_PER_NONZERO_SETUP * nnz
        csc = nnz * 2 * _FLOAT + vector                  # values, 64-bit indices, pointers
        if solver == "sparse":
            est.native_parts["sparse matrices and LU"] = 3 * csc
        else:
            est.native_parts["Krylov vectors"] = (_KRYLOV_DIM + 5) * vector
            est.native_parts["preconditioner LU"] = 2 * csc
    return est


# --------------------------------------------------------------------- available memory
def _read_int(path: str) -> int | None:
    try:
        text = Path(path).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def _meminfo() -> int | None:
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


@functools.cache
def _cgroup_files() -> tuple[tuple[str, str], ...]:
    """``(limit, usage)`` files of this process's memory cgroups (v2 and v1, in the order
    of ``/proc/self/cgroup``), found once per process: a process does not move."""
    try:
        lines = Path("/proc/self/cgroup").read_text().splitlines()
    except OSError:
        return ()
    files = []
    for line in lines:
        parts = line.split(":", 2)
        if len(parts) != 3:
            continue
        if parts[0] == "0" and parts[1] == "":                        # cgroup v2
            base = "/sys/fs/cgroup" + parts[2].rstrip("/")
            files.append((base + "/memory.max", base + "/memory.current"))
        elif "memory" in parts[1].split(","):                          # cgroup v1
            base = "/sys/fs/cgroup/memory" + parts[2].rstrip("/")
            files.append((base + "/memory.limit_in_bytes", base + "/memory.usage_in_bytes"))
    return tuple(files)


def _cgroup() -> int | None:
    """The memory limit of this process's cgroup minus its usage (v2, else v1)."""
    for limit_file, used_file in _cgroup_files():
        limit, used = _read_int(limit_file), _read_int(used_file)
        if limit is not None and used is not None and limit < 1 << 60:
            return max(limit - used, 0)
    return None


def _address_space() -> int | None:
    """``ulimit -v`` minus the address space in use, if a limit is set."""
    try:
        import resource
        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, ValueError, OSError):
        return None
    if soft == resource.RLIM_INFINITY:
        return None
    used = 0
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmSize:"):
                used = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return max(soft - used, 0)


def available_memory() -> tuple[int, str] | None:
    """``(bytes, where from)``: the least of the limits that apply, or ``None`` if none
    can be read (then no run is refused for its size)."""
    found = [(value, name) for value, name in (
        (_meminfo(), "MemAvailable"), (_cgroup(), "cgroup limit"),
        (_address_space(), "ulimit -v")) if value is not None]
    return min(found) if found else None


def _size(nbytes: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB", "PB"):
        if nbytes < 1000 or unit == "PB":
            return f"{nbytes:.3g} {unit}"
        nbytes /= 1000
    raise AssertionError  # pragma: no cover


def check_memory(est: MemoryEstimate, cfg: Config,
                 available: tuple[int, str] | None = None) -> MemoryEstimate:
    """Refuse (ConfigError naming ``grid.cells`` or ``time.outputs``) a run of ``cfg``
    whose estimate ``est`` exceeds :data:`MEMORY_FRACTION` of the available memory;
    return the estimate.  ``available``: ``(bytes, where from)``, default
    :func:`available_memory`."""
    available = available if available is not None else available_memory()
    if available is None or est.total <= MEMORY_FRACTION * available[0]:
        return est
    avail, source = available
    outputs = cfg.time.outputs
    shown_outputs = outputs if isinstance(outputs, int) else f"a list of {len(outputs)} times"
    if est.total_with_outputs(2) <= MEMORY_FRACTION * avail:   # the outputs are too many
        head = f"time.outputs = {shown_outputs} (with grid.cells = {est.cells})"
    else:                                                      # the grid alone is too big
        head = f"grid.cells = {est.cells}"
    raise ConfigError(
        f"{head}: the run would need about {_size(est.total)} of memory "
        f"({_size(est.total - est.output_bytes)} for the state and the solver, "
        f"{_size(est.output_bytes)} for {est.outputs} output times x {est.cells} cells), "
        f"more than {MEMORY_FRACTION:.0%} of the {_size(avail)} available ({source}); "
        f"use fewer grid.cells or time.outputs")


# --------------------------------------------------------------------- output paths
def check_writable(path: str | os.PathLike, option: str) -> None:
    """Refuse (ConfigError naming ``option``, e.g. ``-o``) a file path that cannot be
    written: a folder, under a file, a name too long, or in a folder where no file can
    be created.

    Missing parent folders are fine when the nearest existing one is writable (the
    writers create them).  The check creates there a temporary file named as the atomic
    writers name theirs (:func:`bcre_mol.io.dataset.atomic_path`) and removes it at once:
    nothing is left behind.
    """
    target = Path(path)
    try:
        if target.is_dir():
            raise ConfigError(f"{option} {target}: is a folder; give a file name such as "
                              f"{target / 'run.nc'}")
        folder = target.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise ConfigError(f"{option} {target}: '{folder}' is a file, not a folder")
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise ConfigError(f"{option} {target}: cannot create this file ({reason})") from None
    os.close(fd)
    os.unlink(probe)


#: file suffixes of a netCDF output (``-o``): another suffix is refused, not written
#: silently as netCDF under a misleading name
NETCDF_SUFFIXES = (".nc", ".nc4", ".cdf", ".netcdf")


def check_output_path(path: str | os.PathLike, option: str) -> None:
    """Refuse (ConfigError naming ``option``) an output path that does not end in a
    netCDF suffix (:data:`NETCDF_SUFFIXES`, any case) or cannot be written
    (:func:`check_writable`)."""
    target = Path(path)
    try:
        folder = target.is_dir()
    except OSError:                                # e.g. a name too long: said below
        folder = False
    if folder:
        check_writable(target, option)             # says it is a folder
    if target.suffix.lower() not in NETCDF_SUFFIXES:
        check_writable(target, option)             # a folder or an unusable name first
        raise ConfigError(f"{option} {target}: the result is a netCDF file; give a name "
                          f"ending in {', '.join(NETCDF_SUFFIXES)} (e.g. "
                          f"{target.with_suffix('.nc').name})")
    check_writable(target, option)
