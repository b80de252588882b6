"""The study engine's goals, measured side by side in one run.

    python benchmarks/sweep.py                  # 16 members of ~1 s, 200 tiny members
    python benchmarks/sweep.py --members 8 --tiny 100 --cells 2000    # quicker

1. **Parallel sweep vs serial.**  ``--members`` members of ``--cells`` cells (the default
   example to ``--t-end``, ``parameters.gamma`` varied so that every member differs) run
   one after another in this process (``bcre_mol.simulate``), and as a sweep on a fresh
   ``LocalCluster`` of ``--workers`` worker processes, the cluster's start (and the
   imports in each worker) included; then the same sweep again on the now warm cluster.
   The serial pass runs before and after the sweeps and its mean is the reference (the
   machine is shared).  Goal: cold sweep <= 0.6 x serial on 2 workers.  On a shared
   machine the processes get a share of a core each: the CPU times (this process's, and
   each worker's through psutil, imports included) give the same ratio as it would be
   with a core to each process, the busiest worker's CPU time against the serial one.
2. **Scheduling overhead per member** on the warm cluster: ``--tiny`` members of 8
   cells (a few ms each) as a sweep, against the same members run serially:
   ``overhead = (workers * wall_sweep - serial) / members`` is the worker time each
   member costs beyond its own run (submit, schedule, pickle the Dataset back, build the
   summary).  Also the round trip of a no-op task.  Goal: <= 50 ms.
3. **Adding a member never changes another**: the sweep's members against the serial
   runs, and a sweep of half the tiny members against the full one, bitwise.

Prints a table and the goals, writes ``--out`` (JSON, default ``benchmarks/sweep.json``).
Wall times on a shared machine vary from run to run; the ratios measured side by side
in one run are the figures that count.
"""
from __future__ import annotations

import argparse
import json
import operator
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

import bcre_mol
from bcre_mol import studies
from bcre_mol.studies.engine import run_tasks


def _same(a, b) -> bool:
    return all(np.array_equal(a[v].values, b[v].values) for v in a.variables)


def _worker_cpu() -> dict[int, float]:
    """CPU seconds (user + system) of each child process (the LocalCluster's workers)."""
    import psutil                          # a dependency of distributed

    out = {}
    for child in psutil.Process().children(recursive=True):
        try:
            t = child.cpu_times()
        except psutil.Error:
            continue
        out[child.pid] = t.user + t.system
    return out


def _serial(cfg, vary_key, values):
    """Wall time, CPU time of this process, and the Datasets of the members run here."""
    start, cpu = time.perf_counter(), time.process_time()
    out = [bcre_mol.simulate(cfg.with_overrides({vary_key: v})) for v in values]
    return time.perf_counter() - start, time.process_time() - cpu, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--members", type=int, default=16)
    ap.add_argument("--cells", type=int, default=8000)
    ap.add_argument("--t-end", type=float, default=2.0)      # ~1 s of CPU per member
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--tiny", type=int, default=200)
    ap.add_argument("--out", default=str(Path(__file__).with_name("sweep.json")))
    args = ap.parse_args(argv)

    key = "parameters.gamma"
    cfg = bcre_mol.load_config(None).with_overrides(
        {"grid.cells": args.cells, "time.t_end": args.t_end})
    values = [round(float(g), 6) for g in np.linspace(0.5, 2.0, args.members)]
    tiny_cfg = bcre_mol.load_config(None).with_overrides(
        {"grid.cells": 8, "time.t_end": 0.05, "time.outputs": 2})
    tiny_values = [round(float(g), 6) for g in np.linspace(0.5, 2.0, args.tiny)]

    print(f"# {args.members} members: default example, {args.cells} cells, t_end = "
          f"{args.t_end:g}; {args.workers} workers; os.cpu_count() = {os.cpu_count()}",
          file=sys.stderr)
    serial_1, cpu_1, serial_runs = _serial(cfg, key, values)
    print(f"# serial pass 1: {serial_1:.2f} s", file=sys.stderr)

    t0 = time.perf_counter()
    main_cpu0 = time.process_time()
    with studies.cluster(args.workers) as client:
        t_started = time.perf_counter()
        cold = studies.sweep(cfg, {key: values}, client=client, progress=False)
        t_cold = time.perf_counter()
        cpu_cold = _worker_cpu()            # since each worker started: imports included
        main_cpu_cold = time.process_time() - main_cpu0
        warm = studies.sweep(cfg, {key: values}, client=client, progress=False)
        t_warm = time.perf_counter()
        cpu_warm = {pid: c - cpu_cold.get(pid, 0.0) for pid, c in _worker_cpu().items()}
        # tiny members: scheduling overhead
        serial_tiny, _, tiny_runs = _serial(tiny_cfg, key, tiny_values)
        t1 = time.perf_counter()
        tiny = studies.sweep(tiny_cfg, {key: tiny_values}, client=client, progress=False)
        wall_tiny = time.perf_counter() - t1
        half = studies.sweep(tiny_cfg, {key: tiny_values[::2]}, client=client,
                             progress=False)
        t1 = time.perf_counter()
        for _ in run_tasks(client, [(operator.neg, (i,)) for i in range(args.tiny)]):
            pass
        wall_noop = time.perf_counter() - t1
        t_close = time.perf_counter()
    t_closed = time.perf_counter()
    serial_2, cpu_2, _ = _serial(cfg, key, values)
    print(f"# serial pass 2: {serial_2:.2f} s", file=sys.stderr)
    serial = 0.5 * (serial_1 + serial_2)

    cold_wall = t_cold - t0
    warm_wall = t_warm - t_cold
    member_s = np.asarray(cold.dataset.member_wall_time_s.values, float)
    member_cpu = np.asarray(cold.dataset.member_cpu_time_s.values, float)
    equal_serial = sum(_same(studies.member(cold, **{key: v}), s)
                       for v, s in zip(values, serial_runs))
    equal_warm = sum(_same(studies.member(cold, **{key: v}), studies.member(warm, **{key: v}))
                     for v in values)
    equal_tiny = sum(_same(studies.member(tiny, **{key: v}), s)
                     for v, s in zip(tiny_values, tiny_runs))
    equal_half = sum(_same(studies.member(half, **{key: v}), studies.member(tiny, **{key: v}))
                     for v in tiny_values[::2])
    overhead = (args.workers * wall_tiny - serial_tiny) / args.tiny
    serial_cpu = 0.5 * (cpu_1 + cpu_2)
    # what the ratios would be with a core to each process: the busiest worker's CPU
    # time against the serial CPU time (the sweep's critical path in CPU seconds)
    cpu_ratio_cold = max(cpu_cold.values()) / serial_cpu
    cpu_ratio_warm = max(cpu_warm.values()) / serial_cpu
    noop = wall_noop / args.tiny
    results = {
        "machine": {"cpu_count": os.cpu_count(), "python": platform.python_version(),
                    "load_average": os.getloadavg()},
        "members": args.members, "cells": args.cells, "t_end": args.t_end,
        "workers": args.workers,
        "serial_s": [serial_1, serial_2], "serial_mean_s": serial,
        "serial_cpu_s": [cpu_1, cpu_2],
        "member_in_worker_s_mean": float(np.mean(member_s)),
        "member_in_worker_cpu_s_mean": float(np.mean(member_cpu)),
        "cluster_start_s": t_started - t0, "sweep_cold_s": cold_wall,
        "sweep_warm_s": warm_wall, "cluster_close_s": t_closed - t_close,
        "ratio_cold": cold_wall / serial, "ratio_cold_with_close": (t_closed - t0 -
                                                                    (t_close - t_cold)) / serial,
        "ratio_warm": warm_wall / serial,
        "worker_cpu_cold_s": sorted(cpu_cold.values()),
        "worker_cpu_warm_s": sorted(cpu_warm.values()),
        "main_process_cpu_cold_s": main_cpu_cold,
        "cpu_ratio_cold": cpu_ratio_cold, "cpu_ratio_warm": cpu_ratio_warm,
        "cpu_share_serial": serial_cpu / serial,
        "cpu_share_sweep_warm": sum(cpu_warm.values()) / (args.workers * warm_wall),
        "tiny_members": args.tiny, "tiny_serial_s": serial_tiny, "tiny_sweep_s": wall_tiny,
        "overhead_per_member_s": overhead, "noop_task_s": noop,
        "equal_to_serial": f"{equal_serial}/{args.members}",
        "equal_cold_warm": f"{equal_warm}/{args.members}",
        "tiny_equal_to_serial": f"{equal_tiny}/{args.tiny}",
        "half_sweep_equal_to_full": f"{equal_half}/{len(tiny_values[::2])}",
    }
    print("\n| measure | value |\n|---|---|")
    rows = [
        ("serial, one process (mean of the passes before and after)",
         f"{serial:.2f} s ({serial_1:.2f}, {serial_2:.2f}); CPU {cpu_1:.2f}, {cpu_2:.2f} s"),
        ("one member in a worker (cold sweep), mean wall / CPU",
         f"{np.mean(member_s):.2f} s / {np.mean(member_cpu):.2f} s"),
        (f"sweep on a new {args.workers}-worker LocalCluster, start included",
         f"{cold_wall:.2f} s (start {t_started - t0:.2f} s)"),
        ("the same sweep again, warm cluster", f"{warm_wall:.2f} s"),
        ("cluster close", f"{t_closed - t_close:.2f} s"),
        ("CPU of each worker: cold sweep (since its start) / warm sweep",
         " + ".join(f"{c:.2f}" for c in sorted(cpu_cold.values())) + " s / "
         + " + ".join(f"{c:.2f}" for c in sorted(cpu_warm.values())) + " s"),
        ("CPU of this process (client, scheduler, nannies) to the end of the cold sweep",
         f"{main_cpu_cold:.2f} s"),
        ("share of a core: serial process / each worker (warm)",
         f"{results['cpu_share_serial']:.0%} / {results['cpu_share_sweep_warm']:.0%}"),
        ("busiest worker's CPU / serial CPU: cold / warm",
         f"{cpu_ratio_cold:.2f} / {cpu_ratio_warm:.2f}"),
        (f"{args.tiny} tiny members: serial / sweep",
         f"{serial_tiny:.3f} s / {wall_tiny:.3f} s"),
        ("no-op task round trip (per task)", f"{1e3 * noop:.2f} ms"),
    ]
    for name, value in rows:
        print(f"| {name} | {value} |")
    goals = [
        (f"cold sweep <= 0.6 x serial ({args.members} members, {args.workers} workers)",
         f"{results['ratio_cold']:.2f} x (warm {results['ratio_warm']:.2f} x; with the "
         f"close {results['ratio_cold_with_close']:.2f} x)", results["ratio_cold"] <= 0.6),
        ("the same in CPU time (a core to each process)",
         f"{cpu_ratio_cold:.2f} x (warm {cpu_ratio_warm:.2f} x)", cpu_ratio_cold <= 0.6),
        ("scheduling overhead per member <= 50 ms", f"{1e3 * overhead:.1f} ms",
         overhead <= 0.05),
        ("adding a member changes no other (bitwise)",
         f"sweep = serial {equal_serial}/{args.members}, tiny {equal_tiny}/{args.tiny}; "
         f"half sweep = full {equal_half}/{len(tiny_values[::2])}",
         equal_serial == args.members and equal_tiny == args.tiny
         and equal_half == len(tiny_values[::2])),
    ]
    print("\n| goal | measured | met |\n|---|---|---|")
    for name, value, met in goals:
        print(f"| {name} | {value} | {'yes' if met else 'no'} |")
    results["goals_met"] = {name: bool(met) for name, _, met in goals}
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    print(f"\nwrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
