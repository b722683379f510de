"""Tests of snake-sweep: a real Dask scheduler and worker as processes on loopback.

The scheduler (``python -m distributed.cli.dask_scheduler``) and one worker process
(``python -m distributed.cli.dask_worker``) are started once for the module; the sweeps are
tiny (runs of a fraction of a second) so the file stays quick.
"""

from __future__ import annotations

import csv
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from snake_study import experiment, sweep
from snake_study.run import run_experiment
from snake_study.scenario import setup_from_mapping
from snake_study.sweep_claims import evaluate_claims, write_claims
from snake_study.sweep_spec import SweepSpecError, spec_from_mapping
from snake_study.sweep_task import window_column, window_metrics

#: Timing keys of summary.json: measured, so not reproducible between two runs.
TIMING_KEYS = ("wall_s", "real_time_factor")

TINY = """\
duration_s: 0.3
controllers: [proposed, ordinary]
base:
  controller: {n_directions: 8}
grid:
  controller.alpha_m_frame: [velocity, world]
  sim.initial.head_velocity_mps: [[0.05, 0.0], [0.0, 0.1]]
"""


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory):
    """Address of a scheduler on loopback with one worker process joined."""
    from distributed import Client

    d = tmp_path_factory.mktemp("dask")
    sfile = d / "scheduler.json"
    env = dict(os.environ)
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    sched = subprocess.Popen(
        [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
         "--port", "0", "--no-dashboard", "--scheduler-file", str(sfile)],
        stdout=subprocess.DEVNULL, stderr=(d / "scheduler.log").open("w"), env=env)
    procs = [sched]
    try:
        deadline = time.monotonic() + 60
        while not sfile.exists() or not sfile.read_text().strip():
            assert sched.poll() is None, (d / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler wrote no scheduler file"
            time.sleep(0.1)
        address = json.loads(sfile.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        worker = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", address, "--host",
             "127.0.0.1", "--nworkers", "1", "--nthreads", "1", "--no-dashboard"],
            stdout=subprocess.DEVNULL, stderr=(d / "worker.log").open("w"), env=env)
        procs.append(worker)
        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for p in reversed(procs):
            _stop(p)


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def _spec(tmp_path: Path, text: str) -> Path:
    f = tmp_path / "spec.yaml"
    f.write_text(text)
    return f


def test_tiny_spec_rows_equal_snake_experiment(scheduler, tmp_path, capsys):
    out = tmp_path / "out"
    rc = sweep.main([str(_spec(tmp_path, TINY)), "--out", str(out), "--scheduler", scheduler])
    err = capsys.readouterr().err
    assert rc == 0, err
    assert "8/8 runs done" in err and "ETA" in err
    rows = _rows(out / "results.csv")
    assert len(rows) == 8
    header = list(rows[0])
    assert header[:4] == ["point", "controller.alpha_m_frame", "sim.initial.head_velocity_mps",
                          "controller"]
    assert {(r["controller.alpha_m_frame"], r["sim.initial.head_velocity_mps"], r["controller"])
            for r in rows} == {(f, v, k) for f in ("velocity", "world")
                               for v in ("[0.05, 0.0]", "[0.0, 0.1]")
                               for k in ("proposed", "ordinary")}
    # two rows against the command itself: every numeric key of its summary.json, exactly
    for frame, kind in (("world", "proposed"), ("velocity", "ordinary")):
        row = next(r for r in rows if r["controller.alpha_m_frame"] == frame
                   and r["sim.initial.head_velocity_mps"] == "[0.0, 0.1]"
                   and r["controller"] == kind)
        exp_dir = tmp_path / f"exp-{frame}-{kind}"
        assert experiment.main(["--controller", kind, "--duration", "0.3", "--config",
                                str(out / "points" / f"{row['point']}.yaml"), "--out",
                                str(exp_dir), "--no-figures", "--quiet"]) == 0
        summary = json.loads((exp_dir / "summary.json").read_text())
        numeric = [k for k, v in summary.items()
                   if isinstance(v, (int, float)) and not isinstance(v, bool)]
        assert set(numeric) <= set(header)
        for k in numeric:
            if k not in TIMING_KEYS:
                assert float(row[k]) == summary[k], k
    # the world frame changes the proposed run (it is a real parameter)
    prop = [r for r in rows if r["controller"] == "proposed"
            and r["sim.initial.head_velocity_mps"] == "[0.0, 0.1]"]
    assert prop[0]["mean_torque_Nm"] != prop[1]["mean_torque_Nm"]
    assert (out / "claims.md").read_text().count("Not available") == 2
    capsys.readouterr()


def test_workers_use_one_blas_thread(scheduler):
    from distributed import Client

    with Client(scheduler, timeout=30) as client:
        seen = client.run(lambda: {v: os.environ.get(v) for v in sweep.BLAS_VARIABLES})
    assert seen and all(set(v.values()) == {"1"} for v in seen.values())


@pytest.mark.parametrize("text, match", [
    ("duration_s: 1\ngrids: {}\n", r"unknown key\(s\) \['grids'\]"),
    ("duration_s: 1\ngrid: {controller.lookahed_m: [1.0]}\n",
     r"grid key 'controller\.lookahed_m' is not a config key"),
    ("duration_s: 1\ngrid: {controller.horizon_s: []}\n",
     r"grid key 'controller\.horizon_s' has an empty list"),
    ("duration_s: 1\ngrid: {controller.horizon_s: [0.5, -1.0]}\n",
     r"grid key 'controller\.horizon_s' value -1\.0: controller\.horizon_s must be > 0"),
    ("duration_s: 1\ngrid: {controller.alpha_m_frame: [velocity, body]}\n",
     r"grid key 'controller\.alpha_m_frame' value 'body'"),
    ("duration_s: 1\nbase: {sim: {dt_s: 0.003}}\n", r"base: .*control_period_s"),
    ("duration_s: 1\npoints: [{controller.v_mps: 0.3}, {controller.k_per_s: 1.0}]\n",
     r"points\[1\] sets the keys"),
    ("duration_s: 1\ncontrollers: [proposed, fancy]\n", r"controllers: 'fancy'"),
])
def test_bad_spec_fails_before_anything_runs(text, match, tmp_path, capsys):
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as exc:
        sweep.main([str(_spec(tmp_path, text)), "--out", str(out), "--scheduler",
                    "tcp://127.0.0.1:9"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "snake-sweep: error:" in err
    assert re.search(match, err), err
    assert not out.exists()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_dead_address_fails_naming_it(tmp_path, capsys, monkeypatch):
    assert sweep.DEFAULT_CONNECT_TIMEOUT_S + sweep.WORKER_WAIT_S < 60.0
    address = f"tcp://127.0.0.1:{_free_port()}"
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)
    t0 = time.monotonic()
    rc = sweep.main([str(_spec(tmp_path, TINY)), "--out", str(tmp_path / "out"),
                     "--connect-timeout", "3"])
    assert rc == 1
    assert time.monotonic() - t0 < 60.0
    err = capsys.readouterr().err
    assert f"cannot reach the Dask scheduler at {address!r}" in err


def test_resume_after_a_kill(scheduler, tmp_path, capsys):
    spec = _spec(tmp_path, """\
duration_s: 1.5
controllers: [proposed]
grid:
  controller.lookahead_m: [1.0, 1.5, 2.0, 2.5, 3.0, 3.5]
""")
    out = tmp_path / "out"
    results = out / "results.csv"
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        [sys.executable, "-m", "snake_study.sweep", str(spec), "--out", str(out),
         "--scheduler", scheduler, "--quiet"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env, start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not results.exists() or len(_rows(results)) < 2:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "no rows written"
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
        proc.stderr.close()
    before = _rows(results)
    assert 2 <= len(before) < 6, "the sweep finished before it was killed"
    with results.open("a") as fh:  # a row cut in the middle by the kill
        fh.write(before[0]["point"] + ",2.0,prop")
    rc = sweep.main([str(spec), "--out", str(out), "--scheduler", scheduler, "--resume"])
    assert rc == 0
    assert f"{len(before)} from before" in capsys.readouterr().err
    after = _rows(results)
    assert len(after) == 6
    assert after[:len(before)] == before  # kept as they were
    assert sorted(r["controller.lookahead_m"] for r in after) == [
        "1.0", "1.5", "2.0", "2.5", "3.0", "3.5"]
    # a finished sweep again: nothing to run; without --resume: refused
    assert sweep.main([str(spec), "--out", str(out), "--scheduler", scheduler,
                       "--resume"]) == 0
    assert len(_rows(results)) == 6
    with pytest.raises(SystemExit):
        sweep.main([str(spec), "--out", str(out), "--scheduler", scheduler])
    assert "pass --resume" in capsys.readouterr().err


def test_window_of_a_longer_run_is_the_shorter_run():
    """run<W>s.* of a run equals the second-half metrics of a run of duration W, exactly."""
    setup = setup_from_mapping({"controller": {"n_directions": 8}})
    long = run_experiment("proposed", setup, 0.6)
    short = run_experiment("proposed", setup, 0.3)
    from snake_study.metrics import run_summary

    s = run_summary(short)
    w = window_metrics(long, 0.3)
    for m in ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm"):
        assert w[window_column(0.3, m)] == s[m]
    assert window_metrics(short, 0.6) is None


def test_claims_count_where_each_claim_holds(tmp_path):
    spec = spec_from_mapping({"duration_s": 30, "grid": {"controller.horizon_s": [0.1, 0.5]}})
    a, b = spec.points
    cols = {window_column(30.0, m): None for m in
            ("winding_amplitude_m", "mean_side_force_N", "mean_torque_Nm")}

    def row(p, kind, w, f, t):
        vals = dict(zip(cols, (repr(w), repr(f), repr(t)), strict=True))
        return {"point": p.point_id, "controller": kind, **vals, "error": ""}

    rows = [row(a, "proposed", 0.6, 0.5, 0.09), row(a, "ordinary", 0.1, 1.2, 0.05),
            row(b, "proposed", 0.6, 1.1, 0.09), row(b, "ordinary", 0.06, 0.8, 0.05)]
    res = evaluate_claims(spec, rows, 30.0)
    assert res.holds == {"winding": (True, True), "side_force": (True, False),
                         "torque": (True, True), "all": (True, False)}
    cols_all = ["point", "controller.horizon_s", "controller", *cols, "error"]
    with (tmp_path / "results.csv").open("w", newline="") as fh:
        w = csv.DictWriter(fh, cols_all)
        w.writeheader()
        for r in rows:
            w.writerow({**r, "controller.horizon_s": ""})
    text = write_claims(spec, tmp_path, figure=True).read_text()
    assert "| mean ‖f‖ >= 2x smaller with proposed (F_o / F_p >= 2) | 1 of 2 points |" in text
    assert "`controller.horizon_s` 0.1: 1/1, 0.5: 0/1" in text
    assert "Not available: the runs last 30 s." in text
    assert (tmp_path / "claims.png").stat().st_size > 1000


def test_spec_values_reach_the_setup():
    spec = spec_from_mapping({"duration_s": 1, "base": {"controller": {"n_directions": 12}},
                              "grid": {"sim.initial.serpenoid_a_rad": [0.1]},
                              "points": [{"controller.alpha_m_frame": "world"}]})
    (p,) = spec.points
    setup = setup_from_mapping(p.document)
    assert setup.controller.n_directions == 12
    assert setup.controller.alpha_m_frame == "world"
    assert setup.sim.initial.serpenoid_a_rad == 0.1
    with pytest.raises(SweepSpecError, match="points\\[0\\] key 'sim.initial.serpenoid_a_rad' "
                                             "is also a grid key"):
        spec_from_mapping({"duration_s": 1, "grid": {"sim.initial.serpenoid_a_rad": [0.1]},
                           "points": [{"sim.initial.serpenoid_a_rad": 0.2}]})
