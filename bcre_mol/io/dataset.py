"""The output Dataset, its atomic netCDF4 writer and the restart reader.

Layout (``docs/model.md``, "Output"): coordinates ``t`` and ``x`` (cell centres), cell edges
``x_edges`` on dimension ``x_face``; fields ``R, S, h, rolling_height, v, exchange`` on
``(t, x)``; the mass balance ``mass, inflow, outflow, source, mass_error`` on ``t``:

    mass(t)       = sum_i (R_i + S_i) dx
    mass_error(t) = mass(t) - mass(0) - inflow(t) + outflow(t) - source(t)

The files follow the CF conventions 1.10. CF names are case-insensitive, so the rolling height
(the paper's ``r``) is stored as ``rolling_height``, not ``r`` next to ``R``; files written
with the old name are read by :func:`open_dataset` under the new one. The model is
dimensionless, so every variable has ``units = "1"`` and none has a ``standard_name`` (the
CF standard names that would fit, ``time`` or ``projection_x_coordinate``, require units of
time or length). ``history`` records the command or call that made the file, after a UTC
time stamp.

``attrs["status"]`` says how the run ended: ``"ok"`` (reached ``t_end``), ``"failed"`` (the
solver, ``solver.max_steps`` or an error stopped it) or ``"interrupted"`` (a signal, or a
checkpoint written while the run went on); ``attrs["message"]`` says more in one line.  A run
that stopped between two output times has the state it stopped at as its last time.
"""

from __future__ import annotations

import contextlib
import datetime
import functools
import importlib.metadata
import os
import pathlib
import signal
import tempfile
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
import xarray as xr

from bcre_mol.errors import ConfigError

try:                                     # the locks xarray's netCDF4 store holds
    from xarray.backends.locks import HDF5_LOCK, NETCDFC_LOCK
    _NETCDF_LOCKS: tuple | None = (NETCDFC_LOCK, HDF5_LOCK)
except ImportError:  # pragma: no cover - another xarray: its own writer then
    _NETCDF_LOCKS = None

__all__ = ["atomic_path", "build_dataset", "history_line", "last_state", "open_dataset",
           "netcdf_attr", "to_netcdf4", "versions", "with_current_names", "write_netcdf"]

CONVENTIONS = "CF-1.10"

_FIELD_NAMES = {
    "R": "rolling phase mass per unit length",
    "S": "static phase mass per unit length",
    "h": "static phase height",
    "rolling_height": "rolling phase height r",
    "v": "rolling velocity at cell centres",
    "exchange": "dS/dt, exchange rate (positive: accretion)",
}


def versions() -> dict[str, str]:
    """The versions recorded in every output (``bcre_mol``, ``sksundae``, ``numpy``), read
    once per process: the installed distributions do not change while it runs, and
    reading their metadata costs about half a millisecond."""
    return dict(_installed_versions())


@functools.cache
def _installed_versions() -> tuple[tuple[str, str], ...]:
    def version(distribution: str) -> str:
        try:
            return importlib.metadata.version(distribution)
        except importlib.metadata.PackageNotFoundError:
            return "unknown"

    return (("bcre_mol", version("bcre-mol")), ("sksundae", version("scikit-sundae")),
            ("numpy", np.__version__))


def netcdf_attr(value: Any) -> str | int | float:
    """One attribute value as netCDF can store it: str, int or float."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    return str(value)


def _attrs(long_name: str, **extra: str) -> dict[str, str]:
    return {"units": "1", "long_name": long_name, **extra}


def _variable(dims: tuple[str, ...], data: np.ndarray, attrs: dict) -> xr.Variable:
    """A Variable of a float array that is already checked: xarray's ``fastpath`` takes
    it as it is (without it, every Variable asks whether its data is a dask array, which
    imports ``dask.array`` when dask is installed: 0.2 s of a cold start)."""
    return xr.Variable(dims, data, attrs, fastpath=True)


def build_dataset(
    *,
    x: np.ndarray,
    x_edges: np.ndarray,
    t: np.ndarray,
    R: np.ndarray,
    S: np.ndarray,
    v: np.ndarray,
    exchange: np.ndarray,
    inflow: np.ndarray,
    outflow: np.ndarray,
    source: np.ndarray,
    rho_s: float,
    rho_r: float,
    dx: float,
    attrs: Mapping[str, Any],
) -> xr.Dataset:
    """Assemble the output Dataset of a run.

    ``x`` (n,) cell centres, ``x_edges`` (n+1,), ``t`` (m,); ``R, S, v, exchange`` (m, n);
    ``inflow, outflow, source`` (m,) cumulative masses through the left face, the right face and
    from sources. ``h = S / rho_s``, ``rolling_height = r = R / rho_r``, ``mass`` and
    ``mass_error`` are derived here. ``attrs`` (title, config, status, solver counters,
    ``history``, ...) are copied, converted to netCDF types (bool -> int, None -> ""), and
    completed with ``Conventions`` and the versions of ``bcre_mol``, ``sksundae`` and ``numpy``.
    """
    x = np.asarray(x, dtype=float)
    x_edges = np.asarray(x_edges, dtype=float)
    t = np.asarray(t, dtype=float)
    n, m = x.size, t.size
    if x.ndim != 1 or t.ndim != 1 or x_edges.shape != (n + 1,):
        raise ValueError(
            f"build_dataset: x {x.shape}, t {t.shape} must be 1-D and x_edges {x_edges.shape} "
            f"must have shape ({n + 1},)"
        )
    fields = {}
    for name, value in (("R", R), ("S", S), ("v", v), ("exchange", exchange)):
        value = np.asarray(value, dtype=float)
        if value.shape != (m, n):
            raise ValueError(f"build_dataset: {name} has shape {value.shape}, expected {(m, n)}")
        fields[name] = value
    series = {}
    for name, value in (("inflow", inflow), ("outflow", outflow), ("source", source)):
        value = np.asarray(value, dtype=float)
        if value.shape != (m,):
            raise ValueError(f"build_dataset: {name} has shape {value.shape}, expected {(m,)}")
        series[name] = value

    R, S = fields["R"], fields["S"]
    mass = np.sum(R + S, axis=1) * dx
    mass0 = mass[0] if m else 0.0
    mass_error = mass - mass0 - series["inflow"] + series["outflow"] - series["source"]

    tx, tt = ("t", "x"), ("t",)
    data_vars = {
        "R": _variable(tx, R, _attrs(_FIELD_NAMES["R"])),
        "S": _variable(tx, S, _attrs(_FIELD_NAMES["S"])),
        "h": _variable(tx, S / rho_s, _attrs(_FIELD_NAMES["h"],
                                             description=f"h = S / rho_s, rho_s = {rho_s!r}")),
        "rolling_height": _variable(tx, R / rho_r, _attrs(
            _FIELD_NAMES["rolling_height"], description=f"r = R / rho_r, rho_r = {rho_r!r}")),
        "v": _variable(tx, fields["v"], _attrs(_FIELD_NAMES["v"])),
        "exchange": _variable(tx, fields["exchange"], _attrs(_FIELD_NAMES["exchange"])),
        "mass": _variable(tt, mass, _attrs(
            "total mass R+S",
            description=f"mass(t) = sum_i (R_i + S_i) dx, dx = {dx!r}",
        )),
        "inflow": _variable(tt, series["inflow"], _attrs(
            "cumulative mass in through the left face",
            description="inflow(t) = integral from t0 to t of the rolling flux F at the left face "
                        "(positive: into the domain)",
        )),
        "outflow": _variable(tt, series["outflow"], _attrs(
            "cumulative mass out through the right face",
            description="outflow(t) = integral from t0 to t of the rolling flux F at the right "
                        "face (positive: out of the domain)",
        )),
        "source": _variable(tt, series["source"], _attrs(
            "cumulative mass added by sources",
            description="source(t) = integral from t0 to t of sum_i (source_R_i + source_S_i) dx",
        )),
        "mass_error": _variable(tt, mass_error, _attrs(
            "mass balance error",
            description="mass_error(t) = mass(t) - mass(t0) - inflow(t) + outflow(t) - source(t)",
        )),
    }
    coords = {
        "t": _variable(tt, t, _attrs("time")),
        "x": _variable(("x",), x, _attrs("position along the pile (downhill +x)")),
        "x_edges": _variable(("x_face",), x_edges,
                             _attrs("cell edges along the pile (downhill +x)")),
    }
    ds = xr.Dataset(data_vars, coords=coords)
    ds.attrs = {key: netcdf_attr(value) for key, value in attrs.items()}
    ds.attrs.update(Conventions=CONVENTIONS, **versions())
    return ds


#: the signals that stop a run (held back while a temporary file is named)
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def deferred_signals():
    """Hold ``SIGINT`` and ``SIGTERM`` back for the duration of a few statements (such as
    creating a temporary file and remembering its name); they are delivered after."""
    if not hasattr(signal, "pthread_sigmask"):   # pragma: no cover - not on POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str) -> Iterator[pathlib.Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``.

    The parent folder is created if missing. On any exception the temporary file is removed,
    ``path`` is left untouched and the exception propagates. The final file gets the usual
    permissions (0666 minus the umask), not mkstemp's 0600. ``SIGINT``/``SIGTERM`` are held
    back while the temporary file is created and named, so that an abort by a signal
    (:class:`bcre_mol.pipeline.control.Aborted`) never leaves one behind.
    """
    target = pathlib.Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with deferred_signals():
            fd, tmp_name = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.",
                                            suffix=suffix)
            tmp = pathlib.Path(tmp_name)
            os.close(fd)
        yield tmp
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        raise


def history_line(action: str, when: datetime.datetime | None = None) -> str:
    """One line of the CF ``history`` attribute: a UTC time stamp, then what made the file.

    ``history_line("bcre-mol run avalanche")`` gives ``"2024-05-01T12:00:00Z bcre-mol run
    avalanche"``.
    """
    when = when if when is not None else datetime.datetime.now(datetime.timezone.utc)
    stamp = when.astimezone(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{stamp} {' '.join(str(action).split())}"


def write_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> pathlib.Path:
    """Write ``ds`` as netCDF4 to ``path`` atomically (temporary file + ``os.replace``)."""
    target = pathlib.Path(path)
    with atomic_path(target, ".nc.tmp") as tmp:
        to_netcdf4(ds, tmp)
    return target


def to_netcdf4(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Write ``ds`` to ``path`` (not atomically: :func:`write_netcdf`) as xarray's
    ``ds.to_netcdf(path, format="NETCDF4", engine="netcdf4")`` does, with no
    ``_FillValue`` on any variable.

    A plain Dataset (:func:`_plain_layout`: numeric numpy variables without encodings,
    attributes of text and numbers, like every result of :func:`build_dataset`) is
    written with netCDF4 directly, by the same calls in the same order as xarray's
    writer, so the file is the same (the tests compare the bytes).  xarray's writer
    asks dask for the active scheduler and encodes through Variables that check for
    dask arrays, which imports ``dask.array`` and ``distributed`` when they are installed
    (0.4 s of a cold start, only the studies need them).  Any other Dataset goes through
    xarray.
    """
    layout = _plain_layout(ds)
    if layout is None or _NETCDF_LOCKS is None:
        ds.to_netcdf(path, mode="w", format="NETCDF4", engine="netcdf4",
                     encoding={name: {"_FillValue": None} for name in ds.variables})
        return
    import netCDF4

    attrs, dims = layout
    with contextlib.ExitStack() as held:
        for lock in _NETCDF_LOCKS:       # xarray's locks: netCDF-C and HDF5 are not
            held.enter_context(lock)     # thread-safe, a study's threads may write too
        nc = netCDF4.Dataset(os.fspath(path), mode="w", clobber=True, diskless=False,
                             persist=False, format="NETCDF4")
        try:
            for key, value in attrs.items():
                nc.setncattr(key, value)
            for name, size in dims.items():
                nc.createDimension(name, size)
            for name, var in ds.variables.items():
                out = nc.createVariable(
                    varname=name, datatype=var.dtype, dimensions=var.dims, zlib=False,
                    complevel=4, shuffle=True, fletcher32=False, contiguous=False,
                    chunksizes=None, endian="native", least_significant_digit=None,
                    fill_value=None)
                out.setncatts(dict(var.attrs))
                out.set_auto_maskandscale(False)
                out[...] = var.values
        finally:
            nc.close()


_FLOATS = (np.dtype("float32"), np.dtype("float64"))


def _plain_value(value: Any) -> bool:
    return type(value) in (str, int, float)


def _plain_layout(ds: xr.Dataset) -> tuple[dict, dict] | None:
    """``(global attributes, {dimension: size})`` of the file xarray would write for
    ``ds``, if ``ds`` is plain: named by non-empty strings without ``/``, numeric numpy
    variables (``int``, ``uint``, 32 and 64-bit ``float``) of native byte order without
    encodings, attributes that are ``str``, ``int`` or ``float`` (none of the reserved
    ``_Name`` ones), and coordinates that are either dimensions or on dimensions of no
    other variable (xarray lists those in a global ``coordinates`` attribute, as here);
    ``None`` for any other Dataset."""
    variables = ds.variables
    names = list(variables) + list(ds.attrs)
    if (not all(type(k) is str and k and "/" not in k and not k.startswith("_")
                for k in names)
            or ds.encoding.get("unlimited_dims") or "coordinates" in ds.attrs
            or not all(_plain_value(v) for v in ds.attrs.values())):
        return None
    for var in variables.values():
        if (var.encoding or var.chunks is not None or not var.dtype.isnative
                or not (var.dtype.kind in "iu" or var.dtype in _FLOATS)
                or "coordinates" in var.attrs
                or not all(type(k) is str and k and not k.startswith("_")
                           and _plain_value(v) for k, v in var.attrs.items())):
            return None
    loose = sorted(str(c) for c in ds.coords if c not in ds.dims)
    for c in loose:
        cdims = set(variables[c].dims)
        if any(k not in loose and k not in v.dims and cdims <= set(v.dims)
               for k, v in variables.items()):
            return None                  # xarray writes a per-variable attribute then
    attrs = dict(ds.attrs)
    if loose:
        attrs["coordinates"] = " ".join(loose)
    dims: dict[str, int] = {}
    for var in variables.values():
        for name, size in zip(var.dims, var.shape):
            dims.setdefault(name, size)
    return attrs, dims


#: old variable name -> current one (files written by earlier versions)
RENAMED = {"r": "rolling_height"}


def with_current_names(ds: xr.Dataset) -> xr.Dataset:
    """``ds`` with the variables of earlier versions renamed (``r`` -> ``rolling_height``);
    ``ds`` itself when there is nothing to rename."""
    rename = {old: new for old, new in RENAMED.items()
              if old in ds.variables and new not in ds.variables}
    return ds.rename(rename) if rename else ds


def open_dataset(path: str | os.PathLike) -> xr.Dataset:
    """Read a bcre-mol result (netCDF) fully into memory and close the file (so it can be
    overwritten later). A file written with the old name ``r`` of the rolling height gets
    it as ``rolling_height``."""
    return with_current_names(xr.load_dataset(path, engine="netcdf4"))


def _grid(x: np.ndarray) -> str:
    if x.size == 0:
        return "0 cells"
    return f"{x.size} cells, centres x = {x[0]:.6g} ... {x[-1]:.6g}"


def last_state(
    path: str | os.PathLike, *, x_expected: np.ndarray | None = None
) -> tuple[float, np.ndarray, np.ndarray]:
    """``(t_last, R_last, S_last)`` of a bcre-mol output file, for ``initial.from`` restarts.

    Raises ConfigError (one line naming ``initial.from``) if the file is missing, unreadable,
    not a bcre-mol file, or, when ``x_expected`` is given, made on another grid.
    """
    p = pathlib.Path(path)
    if not p.is_file():
        raise ConfigError(f"initial.from: restart file '{p}' does not exist")
    try:
        ds = open_dataset(p)
    except Exception as exc:  # netCDF4/HDF5 raise a variety of types for a bad file
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(f"initial.from: cannot read '{p}' as netCDF ({reason})") from exc
    if "R" in ds.variables and ds["R"].dims == ("t", "y", "x"):
        raise ConfigError(f"initial.from: '{p}' was made on a surface (fields on (t, y, x)); "
                          f"the config is a line (grid.cells an integer)")
    if not all(name in ds.variables for name in ("t", "R", "S")) or any(
        ds[name].dims != ("t", "x") for name in ("R", "S")
    ):
        raise ConfigError(
            f"initial.from: '{p}' is not a bcre-mol output file (needs t and R(t, x), S(t, x))"
        )
    if ds.sizes["t"] == 0:
        raise ConfigError(f"initial.from: '{p}' holds no output times")
    if x_expected is not None:
        x_expected = np.asarray(x_expected, dtype=float)
        x_file = np.asarray(ds["x"].values if "x" in ds.variables else [], dtype=float)
        span = float(np.ptp(x_expected)) if x_expected.size else 0.0
        tol = 1e-12 * (span if span > 0 else 1.0)
        if x_file.shape != x_expected.shape or np.any(np.abs(x_file - x_expected) > tol):
            raise ConfigError(
                f"initial.from: '{p}' was made on another grid ({_grid(x_file)}) "
                f"than the config's ({_grid(x_expected)})"
            )
    R = np.array(ds["R"].values[-1], dtype=float)
    S = np.array(ds["S"].values[-1], dtype=float)
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(S))):
        raise ConfigError(f"initial.from: the last state in '{p}' is not finite (NaN or inf)")
    return float(ds["t"].values[-1]), R, S
