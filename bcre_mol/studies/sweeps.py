"""Sweeps: one config run with every combination of some keys' values.

``sweep(config, {"parameters.gamma": [0.5, 1, 2], "grid.cells": [200, 400]})`` runs the
six members (the product; with ``zip=True`` the values taken together) on the study
engine and returns an :class:`xarray.DataTree`:

* the root holds the **summary**, a Dataset with one dimension per varied key (with
  ``zip``, one dimension ``member`` with a coordinate per key) and, per member, its
  ``status`` and ``message``, the solver's counters (``steps``, ``rhs_evals``,
  ``jac_evals``, ``wall_time_s``), the member's own wall and CPU time in its worker
  (``member_wall_time_s``, ``member_cpu_time_s``), the last time reached ``t_final``,
  the final and the
  largest mass-balance error, the name of its ``group``, and any extra scalars of the
  study (``scalars``, e.g. the functionals of :data:`FUNCTIONALS`);
* ``members/m0000``, ``members/m0001``, ... hold the members' own output Datasets, each
  on its own grid (a failed member keeps what it computed; a member that raised has no
  group).

Written as one netCDF4 file with groups (atomically: a temporary file renamed into
place).  ``resume=True`` reads an earlier file of the same path and keeps every member
whose config (its ``attrs["config"]``) is one of this sweep's and whose status is
``ok`` or ``failed`` (a rerun would give the same result); the others run.
"""
from __future__ import annotations

import builtins
import itertools
import os
import pathlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from bcre_mol.config.schema import Config, load_config, parse_set_option, toml_value
from bcre_mol.errors import ConfigError
from bcre_mol.io.dataset import CONVENTIONS, atomic_path
from bcre_mol.studies.engine import Outcome, client_for, run_member, run_tasks

__all__ = ["Member", "SweepPlan", "SweepInterrupted", "plan_sweep", "parse_vary", "split_values", "sweep",
           "member", "read_sweep", "write_sweep"]

MEMBERS = "members"


# ------------------------------------------------------------------ --vary parsing
def split_values(text: str) -> list[str]:
    """``"1,2,[3, 4],'a,b'"`` -> ``["1", "2", "[3, 4]", "'a,b'"]``: commas inside
    brackets or quotes do not split."""
    parts, depth, quote, current = [], 0, "", []
    for char in text:
        if quote:
            if char == quote:
                quote = ""
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            parts.append("".join(current).strip())
            current = []
            continue
        current.append(char)
    parts.append("".join(current).strip())
    return parts


def parse_vary(items: Sequence[str]) -> dict[str, list]:
    """``["parameters.gamma=0.5,1,2", ...]`` -> ``{"parameters.gamma": [0.5, 1, 2]}``.

    Each value is read as TOML (else as a string), as ``--set`` does.  A key given twice,
    an empty value or a value repeated is a :class:`ConfigError`.
    """
    vary: dict[str, list] = {}
    for item in items:
        key, equals, text = item.partition("=")
        key = key.strip()
        if not equals or not key or not text.strip():
            raise ConfigError(f"--vary {item}: expected KEY=V1,V2,... "
                              f"(e.g. parameters.gamma=0.5,1,2)")
        if key in vary:
            raise ConfigError(f"--vary {key}: given twice; list all its values in one "
                              f"--vary {key}=V1,V2,...")
        values = []
        for part in split_values(text):
            if not part:
                raise ConfigError(f"--vary {item}: empty value in the list")
            values.append(parse_set_option(f"{key}={part}")[1])
        vary[key] = values
    return vary


def _coordinate(values: list) -> np.ndarray:
    """The coordinate of a varied key: numbers stay numbers, anything else is text."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        if all(isinstance(v, int) for v in values):
            return np.asarray(values, dtype=np.int64)
        return np.asarray(values, dtype=float)
    return np.asarray([v if isinstance(v, str) else _toml_text(v) for v in values],
                      dtype=object)


def _toml_text(value: Any) -> str:
    try:
        return toml_value(value)
    except TypeError:
        return repr(value)


# ------------------------------------------------------------------------- planning
@dataclass(frozen=True)
class Member:
    """One run of a sweep: where it sits in the summary, its overrides, its config."""

    position: tuple[int, ...]          # index along each summary dimension
    overrides: dict
    config: Config
    group: str                         # members/<group>

    @property
    def toml(self) -> str:
        """The member's full config as TOML."""
        return self.config.to_toml()


@dataclass(frozen=True)
class SweepPlan:
    """Every member of a sweep, validated, and the shape of its summary."""

    base: Config
    vary: dict[str, list]
    zip: bool
    members: tuple[Member, ...]

    @property
    def dims(self) -> tuple[str, ...]:
        """The summary's dimensions: one per varied key, or ``member`` with ``zip``."""
        return ("member",) if self.zip else tuple(self.vary)

    @property
    def shape(self) -> tuple[int, ...]:
        """The summary's shape along :attr:`dims`."""
        return (len(self.members),) if self.zip else tuple(len(v) for v in self.vary.values())

    def coords(self) -> dict:
        """The summary's coordinates: the values of each varied key along its dimension."""
        if self.zip:
            coords = {"member": ("member", np.arange(len(self.members)))}
            coords.update({key: ("member", _coordinate(values))
                           for key, values in self.vary.items()})
            return coords
        return {key: (key, _coordinate(values)) for key, values in self.vary.items()}


def plan_sweep(config, vary: Mapping[str, Sequence], zip: bool = False) -> SweepPlan:
    """Validate a sweep and list its members (nothing runs).

    Every member's config is built by :meth:`Config.with_overrides`, so an unknown key
    or a value of the wrong type or range is a :class:`ConfigError` here, before any
    member starts.
    """
    base = load_config(config)
    if not vary:
        raise ConfigError("--vary: give at least one KEY=V1,V2,... to sweep over")
    vary = {str(k): list(v) for k, v in vary.items()}
    for key, values in vary.items():
        if not values:
            raise ConfigError(f"--vary {key}: no values")
        coord = _coordinate(values).tolist()      # 1 and 1.0 are the same coordinate
        dup = next((values[i] for i, c in enumerate(coord) if c in coord[:i]), None)
        if dup is not None:
            raise ConfigError(f"--vary {key}: value {_show(dup)} given twice")
    if zip:
        lengths = {key: len(v) for key, v in vary.items()}
        if len(set(lengths.values())) > 1:
            raise ConfigError("--zip: every --vary needs the same number of values ("
                              + ", ".join(f"{k} has {n}" for k, n in lengths.items()) + ")")
        positions = [(i,) for i in range(next(iter(lengths.values())))]
        combos = [{k: v[i] for k, v in vary.items()} for (i,) in positions]
    else:
        positions = list(itertools.product(*(range(len(v)) for v in vary.values())))
        combos = [{k: vary[k][i] for k, i in builtins.zip(vary, pos)} for pos in positions]
    width = max(4, len(str(len(combos) - 1)))
    members = []
    for flat, (pos, overrides) in enumerate(builtins.zip(positions, combos)):
        try:
            cfg = base.with_overrides(overrides)
        except ConfigError as exc:
            shown = ", ".join(f"{k}={_show(v)}" for k, v in overrides.items())
            raise ConfigError(f"--vary: member {shown}: {exc}") from None
        members.append(Member(pos, overrides, cfg, f"m{flat:0{width}d}"))
    return SweepPlan(base, vary, bool(zip), tuple(members))


def _show(value) -> str:
    return f"'{value}'" if isinstance(value, str) else repr(value)


# --------------------------------------------------------------------- the summary
_COUNTERS = ("steps", "rhs_evals", "jac_evals")
_SUMMARY_ATTRS = {
    "status": ("outcome of the member: ok | failed (integrator stopped, partial result "
               "kept) | error (exception, no result) | not-run", None),
    "message": ("the solver's or the exception's message", None),
    "group": ("group of the member's Dataset in this file (empty: none)", None),
    "steps": ("solver steps", "1"),
    "rhs_evals": ("right-hand side evaluations", "1"),
    "jac_evals": ("Jacobian evaluations", "1"),
    "wall_time_s": ("wall time of the integration", "s"),
    "member_wall_time_s": ("wall time of the member in its worker (config, build, "
                           "integration, Dataset)", "s"),
    "member_cpu_time_s": ("CPU time of the member's worker process over the same span "
                          "(below the wall time when the machine is shared)", "s"),
    "t_final": ("last output time reached", "1"),
    "mass_error_final": ("mass_error at the last output time", "1"),
    "mass_error_max": ("largest |mass_error| over the output times", "1"),
}


def _scalars_of(ds: xr.Dataset | None, extra: Callable | None) -> dict[str, float]:
    if ds is None:
        return {}
    err = np.asarray(ds["mass_error"].values, float)
    out = {"t_final": float(ds["t"].values[-1]),
           "mass_error_final": float(err[-1]),
           "mass_error_max": float(np.max(np.abs(err)))}
    if extra is not None:
        out.update({str(k): float(v) for k, v in extra(ds).items()})
    return out


def _summary(plan: SweepPlan, outcomes: Mapping[int, Outcome],
             scalars: Callable | None) -> xr.Dataset:
    shape, dims = plan.shape, plan.dims
    n = len(plan.members)
    text = {name: np.full(n, "", dtype=object) for name in ("status", "message", "group")}
    ints = {name: np.full(n, -1, dtype=np.int64) for name in _COUNTERS}
    floats: dict[str, np.ndarray] = {name: np.full(n, np.nan) for name in
                                     ("wall_time_s", "member_wall_time_s",
                                      "member_cpu_time_s", "t_final",
                                      "mass_error_final", "mass_error_max")}
    extra_names: list[str] = []
    for flat, m in enumerate(plan.members):
        out = outcomes.get(flat)
        if out is None:
            text["status"][flat] = "not-run"
            text["message"][flat] = "the sweep was interrupted before this member finished"
            continue
        text["status"][flat], text["message"][flat] = out.status, out.message
        floats["member_wall_time_s"][flat] = out.wall_time_s
        floats["member_cpu_time_s"][flat] = out.cpu_time_s
        ds = out.dataset
        if ds is None:
            continue
        text["group"][flat] = f"{MEMBERS}/{m.group}"
        for name in _COUNTERS:
            ints[name][flat] = int(ds.attrs.get(name, -1))
        floats["wall_time_s"][flat] = float(ds.attrs.get("wall_time_s", np.nan))
        try:
            values = _scalars_of(ds, scalars)
        except Exception as exc:  # noqa: BLE001 - a scalar that cannot be computed
            text["message"][flat] += f"; scalars not computed ({type(exc).__name__}: {exc})"
            values = _scalars_of(ds, None)
        for name, value in values.items():
            if name not in floats:
                floats[name] = np.full(n, np.nan)
                extra_names.append(name)
            floats[name][flat] = value
    data = {}
    for name, arr in [*text.items(), *ints.items(), *floats.items()]:
        long_name, units = _SUMMARY_ATTRS.get(name, (f"functional {name} at the last "
                                                     f"output time", "1"))
        attrs = {"long_name": long_name, **({"units": units} if units else {})}
        if arr.dtype == object:
            arr = arr.astype(str)
        data[name] = (dims, arr.reshape(shape), attrs)
    ds = xr.Dataset(data, coords=plan.coords())
    for key in plan.vary:
        ds[key].attrs["long_name"] = f"config key {key}"
    statuses = text["status"]
    ds.attrs = {
        "title": f"sweep of {plan.base.title}",
        "description": "summary of a bcre-mol sweep: one dimension per varied key; the "
                       "members' own Datasets are the groups under members/",
        "config": plan.base.to_toml(),
        "vary": "\n".join(f"{k} = {_toml_list(v)}" for k, v in plan.vary.items()),
        "zip": int(plan.zip),
        "members": n,
        "members_ok": int(np.sum(statuses == "ok")),
        "members_failed": int(np.sum(statuses == "failed")),
        "members_error": int(np.sum(statuses == "error")),
        "members_not_run": int(np.sum(statuses == "not-run")),
        "scalars": " ".join(extra_names),
        "Conventions": CONVENTIONS,
    }
    return ds


def _toml_list(values: list) -> str:
    return toml_value(list(values))


def _tree(plan: SweepPlan, outcomes: Mapping[int, Outcome],
          scalars: Callable | None) -> xr.DataTree:
    nodes = {"/": _summary(plan, outcomes, scalars)}
    for flat, m in enumerate(plan.members):
        out = outcomes.get(flat)
        if out is not None and out.dataset is not None:
            ds = out.dataset.copy()
            ds.attrs["member_wall_time_s"] = float(out.wall_time_s)
            ds.attrs["member_cpu_time_s"] = float(out.cpu_time_s)
            ds.attrs["member_overrides"] = "\n".join(
                f"{k} = {_toml_list([v])[1:-1]}" for k, v in m.overrides.items())
            nodes[f"/{MEMBERS}/{m.group}"] = ds
    return xr.DataTree.from_dict(nodes)


# ----------------------------------------------------------------------- the file
def write_sweep(tree: xr.DataTree, path) -> pathlib.Path:
    """Write a sweep's tree as netCDF4 groups, atomically (temporary file, rename)."""
    target = pathlib.Path(path)
    encoding = {}
    for node in tree.subtree:
        own = node.to_dataset(inherit=False)
        encoding[node.path] = {name: {"_FillValue": None} for name in own.variables}
    with atomic_path(target, ".nc.tmp") as tmp:
        tree.to_netcdf(tmp, mode="w", format="NETCDF4", engine="netcdf4", encoding=encoding)
    return target


def read_sweep(path) -> xr.DataTree:
    """A sweep file read fully into memory (and closed, so it can be replaced)."""
    with xr.open_datatree(path, engine="netcdf4") as tree:
        return tree.load().copy()


def _previous(path: pathlib.Path) -> dict[str, Outcome]:
    """Finished members of an earlier sweep file, by their config text."""
    try:
        tree = read_sweep(path)
    except Exception as exc:  # noqa: BLE001 - not netCDF, not readable
        raise ConfigError(f"--resume: cannot read '{path}' as a sweep file "
                          f"({type(exc).__name__}: {' '.join(str(exc).split())})") from None
    summary = tree.dataset
    if "status" not in summary or "group" not in summary:
        raise ConfigError(f"--resume: '{path}' is not a bcre-mol sweep file "
                          f"(no summary status / group)")
    done: dict[str, Outcome] = {}
    status = np.asarray(summary["status"].values).ravel()
    groups = np.asarray(summary["group"].values).ravel()
    for st, group in zip(status, groups):
        if str(st) not in ("ok", "failed") or not str(group):
            continue
        ds = tree[str(group)].to_dataset(inherit=False)
        toml = str(ds.attrs.get("config", ""))
        wall = float(ds.attrs.pop("member_wall_time_s", np.nan))
        cpu = float(ds.attrs.pop("member_cpu_time_s", np.nan))
        ds.attrs.pop("member_overrides", None)
        done[toml] = Outcome(str(st), str(ds.attrs.get("message", "")), ds, wall, cpu)
    return done


def member(tree: xr.DataTree, **where) -> xr.Dataset:
    """The Dataset of the member at the given coordinates of the summary, e.g.
    ``member(tree, **{"parameters.gamma": 0.5})`` (without the summary's coordinates)."""
    point = tree.dataset.sel(where) if where else tree.dataset
    group = str(np.asarray(point["group"].values).item())
    if not group:
        raise KeyError(f"no Dataset for {where}: status {point['status'].values.item()}")
    return tree[group].to_dataset(inherit=False)


# ------------------------------------------------------------------------ sweep()
class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by an interrupt: ``.tree`` holds the members finished so far (the
    others ``not-run``), already written to ``.path`` if the sweep had an output."""

    def __init__(self, tree: xr.DataTree, path: pathlib.Path | None):
        super().__init__("sweep interrupted")
        self.tree, self.path = tree, path


def sweep(config, vary: Mapping[str, Sequence], *, zip: bool = False,
          output: str | os.PathLike | None = None, resume: bool = False, client=None,
          workers: int | None = None, scheduler: str | None = None,
          scalars: Callable[[xr.Dataset], Mapping[str, float]] | None = None,
          progress: bool | None = None, log: Callable[[str], None] | None = None,
          ) -> xr.DataTree:
    """Run a sweep on Dask and return its tree (module doc); write it to ``output``.

    ``config``: as for :func:`bcre_mol.simulate`.  ``vary``: key -> values.
    ``client``: an open ``distributed.Client`` to use (else a cluster is started from
    ``workers`` / ``scheduler``, see :func:`bcre_mol.studies.cluster`).  ``scalars``:
    ``f(member Dataset) -> {name: float}``, extra summary variables (computed here, in
    the calling process).  Bad input raises :class:`ConfigError` before anything runs.
    On ``KeyboardInterrupt`` the members finished so far are written (the others
    ``not-run``, for ``resume``) and :class:`SweepInterrupted` (a ``KeyboardInterrupt``)
    is raised.
    """
    plan = plan_sweep(config, vary, zip)
    if resume and output is None:
        raise ConfigError("--resume needs the output file (-o OUT) of the earlier sweep")
    target = pathlib.Path(output) if output is not None else None
    if target is not None and target.is_dir():
        raise ConfigError(f"-o {target}: is a folder; give a file name such as "
                          f"{target / 'sweep.nc'}")
    previous = _previous(target) if (resume and target.is_file()) else {}
    if resume and not previous and log is not None:
        log(f"--resume: no finished member in '{target}'; running all")
    outcomes: dict[int, Outcome] = {}
    todo = []
    for flat, m in enumerate(plan.members):
        kept = previous.get(m.toml)
        if kept is not None:
            outcomes[flat] = kept
        else:
            todo.append(flat)
    if log is not None and previous:
        log(f"--resume: {len(outcomes)} of {len(plan.members)} members kept from "
            f"'{target}', {len(todo)} to run")
    try:
        if todo:
            with client_for(client, workers, scheduler) as c:
                tasks = [(run_member, (plan.members[flat].toml,)) for flat in todo]
                for i, out in run_tasks(c, tasks, progress=progress, desc="sweep"):
                    outcomes[todo[i]] = out
    except KeyboardInterrupt:
        tree = _tree(plan, outcomes, scalars)
        if target is not None:
            write_sweep(tree, target)
        raise SweepInterrupted(tree, target) from None
    tree = _tree(plan, outcomes, scalars)
    if target is not None:
        write_sweep(tree, target)
    return tree
