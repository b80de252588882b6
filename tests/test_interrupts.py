"""Interrupts keep the result: real signals to a real ``bcre-mol run``, checkpoints,
restarts from them, and the monitor behind them (:mod:`bcre_mol.pipeline.control`)."""
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import bcre_mol
from bcre_mol.io.dataset import open_dataset
from bcre_mol.pipeline.control import Aborted, RunControl

# A run that goes on for minutes: a bump carried round a periodic domain without
# exchange, at a tight tolerance (t_end = 10 takes ~2 s, t_end = 1000 several minutes).
LONG = """\
title = "long run"
[grid]
cells = 200
[model]
exchange = "bcre"
[parameters]
gamma = 0.0
[boundary]
left = "periodic"
right = "periodic"
[initial]
S = "1"
R = "0.3 * exp(-((x - 2) / 0.3)**2)"
[time]
t_end = 1000.0
outputs = 2001
[solver]
rtol = 1e-8
"""
WAIT = 120.0            # seconds to wait for a subprocess event before failing (CI is slow)


def _command():
    exe = Path(sys.executable).with_name("bcre-mol")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "bcre_mol.cli"]


def _start(tmp_path, *extra, command=None):
    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    out = tmp_path / "long.nc"
    cmd = (command or _command()) + ["run", str(cfg), "-o", str(out), "--quiet", *extra]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def _wait_for(predicate, proc, what):
    deadline = time.monotonic() + WAIT
    while not predicate():
        if proc.poll() is not None:
            raise AssertionError(f"the run ended (status {proc.returncode}) before {what}: "
                                 f"{proc.stderr.read()}")
        if time.monotonic() > deadline:
            proc.kill()
            raise AssertionError(f"no {what} within {WAIT} s")
        time.sleep(0.05)


def _finish(proc):
    try:
        out, err = proc.communicate(timeout=WAIT)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    return proc.returncode, err.strip().splitlines()


def _temporaries(folder: Path):
    return [p.name for p in folder.iterdir() if p.name.startswith(".")]


@pytest.mark.slow
@pytest.mark.parametrize("signum,status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_writes_the_result_so_far_and_exits_128_plus_signal(tmp_path, signum, status):
    """Wait for the first checkpoint (the run has progressed), signal, and find every
    output reached plus the current state, later than that checkpoint, marked
    'interrupted', with no temporary file left."""
    proc, out = _start(tmp_path, "--checkpoint-every", "0.5")
    _wait_for(out.exists, proc, "first checkpoint")
    checkpoint = open_dataset(out)
    proc.send_signal(signum)
    code, err = _finish(proc)
    assert code == status, err
    assert "Traceback" not in "\n".join(err)
    assert len(err) == 2 and signal.Signals(signum).name in err[-1] and str(out) in err[-1]
    ds = open_dataset(out)
    assert ds.attrs["status"] == "interrupted"
    assert float(ds.t[-1]) >= float(checkpoint.t[-1]) > 0.0
    assert float(ds.t[-1]) < 1000.0
    assert np.all(np.diff(ds.t.values) > 0)
    outputs = np.linspace(0, 1000, 2001)
    np.testing.assert_allclose(ds.t.values[:-1], outputs[:ds.sizes["t"] - 1])
    assert np.all(np.isfinite(ds.R.values))
    assert _temporaries(tmp_path) == []


def test_kill_9_keeps_the_last_checkpoint_and_the_run_continues_from_it(tmp_path):
    """A checkpoint is a complete file: after SIGKILL it is there, and initial.from
    continues from its last time (the current state when it was written)."""
    proc, out = _start(tmp_path, "--checkpoint-every", "0.3")
    _wait_for(out.exists, proc, "first checkpoint")
    proc.kill()
    proc.wait(timeout=WAIT)
    ds = open_dataset(out)
    assert ds.attrs["status"] == "interrupted" and "checkpoint" in ds.attrs["message"]
    t_last = float(ds.t[-1])
    cont = tmp_path / "cont.nc"
    again = bcre_mol.load_config(ds.attrs["config"]).with_overrides(
        {"initial.from": str(out), "time.t_end": t_last + 0.5, "time.outputs": 3})
    from bcre_mol.cli import main
    toml = tmp_path / "cont.toml"
    toml.write_text(again.to_toml())
    assert main(["run", str(toml), "-o", str(cont), "--quiet"]) == 0
    res = open_dataset(cont)
    assert float(res.t[0]) == t_last and float(res.t[-1]) == pytest.approx(t_last + 0.5)
    np.testing.assert_array_equal(res.R.values[0], ds.R.values[-1])
    np.testing.assert_array_equal(res.S.values[0], ds.S.values[-1])


# the run of _start, with a netCDF writer that stalls once the temporary file of the final
# write exists (checkpoints are written as usual), so that a second signal surely arrives
# while the result is being written
_SLOW_WRITE = """\
import sys, time
import bcre_mol.io.dataset
_write = bcre_mol.io.dataset.to_netcdf4
def slow(ds, path):
    if not ds.attrs.get("message", "").startswith("checkpoint"):
        print("writer: temporary file created", file=sys.stderr, flush=True)
        time.sleep(60)
    return _write(ds, path)
bcre_mol.io.dataset.to_netcdf4 = slow
from bcre_mol.cli import main
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.slow
def test_second_sigint_aborts_at_once_and_leaves_no_temporary_file(tmp_path):
    proc, out = _start(tmp_path, "--checkpoint-every", "0.3",
                       command=[sys.executable, "-c", _SLOW_WRITE])
    _wait_for(out.exists, proc, "first checkpoint")
    proc.send_signal(signal.SIGINT)
    lines = []

    def writing():
        lines.append(proc.stderr.readline())
        return "temporary file created" in lines[-1]

    _wait_for(writing, proc, "the final write's temporary file")
    assert any(".long.nc." in p for p in _temporaries(tmp_path))   # it is there ...
    start = time.monotonic()
    proc.send_signal(signal.SIGINT)
    code, err = _finish(proc)
    waited = time.monotonic() - start
    assert code == 130, lines + err
    assert waited < 50                     # it did not sit out the writer's 60 s
    assert "aborted by a second SIGINT" in err[-1] and "last checkpoint" in err[-1], err
    assert _temporaries(tmp_path) == []    # ... and it is gone
    ds = open_dataset(out)                 # the last checkpoint, intact
    assert ds.attrs["status"] == "interrupted" and "checkpoint" in ds.attrs["message"]


# ---------------------------------------------------------------- the monitor itself
def _snapshot():
    return "result so far"


def test_first_signal_stops_at_the_next_step_second_raises():
    before = signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)
    control = RunControl()
    with control:
        assert control.monitor(0.1, 1, _snapshot) is False
        os.kill(os.getpid(), signal.SIGINT)       # delivered to the handler of RunControl
        time.sleep(0.01)
        assert control.signal == signal.SIGINT
        assert control.monitor(0.2, 2, _snapshot) is True
        with pytest.raises(Aborted) as info:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)
        assert info.value.exit_status == 143
        os.kill(os.getpid(), signal.SIGINT)       # a third: ignored while aborting
        time.sleep(0.01)
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == before


def test_checkpoints_every_so_many_seconds_and_not_more_than_a_tenth_of_the_time():
    now = [0.0]
    saved = []

    def checkpoint(result):
        saved.append(now[0])
        now[0] += cost

    control = RunControl(checkpoint, every=60.0, clock=lambda: now[0])
    cost = 1.0
    with control:
        for step in itertools.count(1):
            now[0] += 1.0                          # one second per step
            control.monitor(float(step), step, _snapshot)
            if now[0] > 400:
                break
    # first once the run has lasted 60 s, then 60 s after the end of the last one (1 s)
    assert saved[:3] == [60.0, 121.0, 182.0] and control.checkpoints == len(saved)
    cost, saved[:] = 20.0, []                      # slow checkpoints: 10 x 20 s apart
    control = RunControl(checkpoint, every=60.0, clock=lambda: now[0])
    now[0] = 0.0
    with control:
        while now[0] < 1000:
            now[0] += 1.0
            control.monitor(now[0], 1, _snapshot)
    assert np.all(np.diff(saved) >= 200.0) and len(saved) >= 3


def test_no_checkpoints_with_every_zero_and_a_failed_one_does_not_stop_the_run():
    calls, errors = [], []
    control = RunControl(lambda r: calls.append(r), every=0.0, clock=lambda: 1e9)
    with control:
        assert not any(control.monitor(t, 1, _snapshot) for t in range(100))
    assert calls == []

    def broken(result):
        raise OSError(28, "No space left on device")

    now = [0.0]
    control = RunControl(broken, every=1.0, on_error=errors.append, clock=lambda: now[0])
    with control:
        for step in range(10):
            now[0] += 1.0
            assert control.monitor(float(step), step, _snapshot) is False
    assert len(errors) >= 3 and isinstance(errors[0], OSError) and control.checkpoints == 0
    with pytest.raises(ValueError):
        RunControl(every=-1.0)


def test_simulate_with_a_monitor_raises_with_the_interrupted_dataset():
    cfg = bcre_mol.load_config(None).with_overrides({"grid.cells": 40, "time.t_end": 1.0,
                                                     "time.outputs": 5})
    with pytest.raises(bcre_mol.IntegrationError) as info:
        bcre_mol.simulate(cfg, monitor=lambda t, steps, snap: t > 0.3)
    ds = info.value.dataset
    assert ds.attrs["status"] == "interrupted"
    assert 0.3 < float(ds.t[-1]) < 1.0 and float(ds.t[-2]) == 0.25


@pytest.mark.slow
def test_sigterm_during_a_sweep_writes_the_members_so_far(tmp_path):
    """A batch scheduler's SIGTERM during ``bcre-mol sweep``: the sweep file is written
    (the unfinished member ``not-run``, for ``--resume``), exit 143, one line."""
    import psutil                                  # a dependency of distributed

    cfg = tmp_path / "long.toml"
    cfg.write_text(LONG)
    out = tmp_path / "sweep.nc"
    proc = subprocess.Popen(_command() + ["sweep", str(cfg), "--vary", "time.t_end=0.5,1000",
                                          "--workers", "1", "-o", str(out), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    parent = psutil.Process(proc.pid)
    _wait_for(lambda: len(parent.children(recursive=True)) > 0, proc, "a worker process")
    time.sleep(5.0)           # the worker imports and starts a member (the long one runs minutes)
    proc.send_signal(signal.SIGTERM)
    code, err = _finish(proc)
    assert code == 143, err
    assert "Traceback" not in "\n".join(err)
    assert "SIGTERM" in err[-1] and str(out) in err[-1] and "--resume" in err[-1], err
    import xarray as xr
    summary = xr.load_dataset(out)
    status = dict(zip(summary["time.t_end"].values.tolist(), summary.status.values.tolist()))
    assert status[1000.0] == "not-run" and status[0.5] in ("ok", "not-run"), status
    assert summary.attrs["members_not_run"] == list(status.values()).count("not-run")
    assert _temporaries(tmp_path) == []
