"""The Ray backend of `reproduce`: the same CSV files as the serial backend, and a killed worker's run resumed.

Skipped where ray is not installed (it is an extra: requirements-cluster.txt; `make test` does not need it).
"""
from __future__ import annotations

import csv
import io
import os
import signal
import threading
import time
from pathlib import Path

import pytest

ray = pytest.importorskip("ray", reason="the Ray backend is optional: pip install -r requirements-cluster.txt")

from prcg_minimal.experiments import checkpoints, cluster, reproduce  # noqa: E402

WALL = {"train_minutes_mean", "train_minutes_median", "train_hours_total"}  # the wall-time columns of the CSVs


def _csvs(root: Path) -> dict:
    """{relative path: rows without wall-time columns} of every CSV under root."""
    out = {}
    for p in sorted(root.rglob("*.csv")):
        rows = list(csv.DictReader(io.StringIO(p.read_text())))
        out[str(p.relative_to(root))] = [{k: v for k, v in r.items() if k not in WALL} for r in rows]
    return out


def _bytes(root: Path) -> dict:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*.csv")) if p.name != "walltime.csv"}


KW = dict(tasks=["point"], tiny=True, iterations=6, seeds=2, episodes=5, physics_episodes=0, verbose=False)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, log_to_driver=False, include_dashboard=False)
    yield
    ray.shutdown()


def test_ray_backend_writes_the_serial_backends_csvs(tmp_path, local_ray):
    reproduce.reproduce("rcg_bias", runs_root=tmp_path / "runs_s", results_root=tmp_path / "serial", **KW)
    cluster.reproduce_ray("rcg_bias", runs_root=tmp_path / "runs_r", results_root=tmp_path / "ray", **KW)
    serial, par = _bytes(tmp_path / "serial"), _bytes(tmp_path / "ray")
    assert len(serial) >= 2 * 3 + 2 and serial.keys() == par.keys()  # 2 runs x (curves, pool, final) + tables
    assert serial == par  # byte for byte
    assert _csvs(tmp_path / "serial") == _csvs(tmp_path / "ray")  # walltime.csv too, its wall-time column aside


def test_a_killed_worker_is_retried_and_the_run_resumes(tmp_path, local_ray):
    kw = {**KW, "seeds": 1, "iterations": 40}
    spec = reproduce.specs("rcg_bias", 1, ["point"], 40, tiny=True)[0]
    lock, ck = tmp_path / "runs_r" / spec.name / ".lock", tmp_path / "runs_r" / spec.name / "checkpoint.pt"
    killed, finished = {}, threading.Event()

    def killer():  # the first checkpoint is on disk: kill the worker process that holds the run's lock
        while not finished.is_set() and "at" not in killed:
            if ck.exists() and lock.exists():
                try:
                    at = checkpoints.load_checkpoint(ck)["iteration"]  # read first: the kill is then after it
                    pid = int(lock.read_text())
                    os.kill(pid, signal.SIGKILL)
                    killed["at"] = at
                except Exception as err:  # noqa: BLE001  (a thread must not die silently)
                    killed.setdefault("errors", []).append(repr(err))
            time.sleep(0.02)

    th = threading.Thread(target=killer)
    th.start()
    try:
        cluster.reproduce_ray("rcg_bias", runs_root=tmp_path / "runs_r", results_root=tmp_path / "ray",
                              checkpoint_every=2, **kw)
    finally:
        finished.set()
        th.join()
    assert killed.get("at", 40) < 40, f"the worker was not killed in the middle of the run: {killed}"
    reproduce.reproduce("rcg_bias", runs_root=tmp_path / "runs_s", results_root=tmp_path / "serial", **kw)
    assert _bytes(tmp_path / "serial") == _bytes(tmp_path / "ray")
    assert _csvs(tmp_path / "serial") == _csvs(tmp_path / "ray")


def test_bad_cpus_per_run_raises(tmp_path):
    with pytest.raises(ValueError, match="cpus_per_run must be >= 1; got 0"):
        cluster.reproduce_ray("rcg_bias", runs_root=tmp_path, results_root=tmp_path, cpus_per_run=0, **KW)


def test_the_cli_backend_flag_reaches_ray(tmp_path, local_ray, capsys):
    from prcg_minimal import __main__ as cli

    cli.main(["reproduce", "rcg_bias", "--tasks", "point", "--tiny", "--iterations", "2", "--seeds", "1", "--episodes",
              "2", "--physics-episodes", "0", "--backend", "ray", "--runs", str(tmp_path / "runs"), "--results",
              str(tmp_path / "res")])
    out = capsys.readouterr().out
    assert "point_rcg-m1_it2_s0_tiny:" in out and "0 runs left" in out  # the driver's line per finished run
    assert (tmp_path / "res" / "runs" / "point_rcg-m1_it2_s0_tiny" / "final.csv").exists()
