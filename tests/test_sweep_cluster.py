"""A sweep on a Dask cluster that loses its workers or its scheduler mid-run: survived
where the cluster comes back (tasks carry their data), else stopped with exit 4, the
chunks on disk kept and the ``--resume`` command that then gives the uninterrupted table."""

from __future__ import annotations

import json
import multiprocessing
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from tests.conftest import invoke
from tests.test_sweep import _slow_spec, _stop

import wmrsim.studies.cluster as cluster
from wmrsim.studies.run import read_table


def _serial_table(spec: Path, tmp_path: Path):
    out = tmp_path / "serial"
    result = invoke("sweep", spec, "--out", out, "--scheduler", "serial", "-q", "--no-plots")
    assert result.exit_code == 0, result.output
    return read_table(out)


def _after_chunks(out: Path, count: int, action, timeout: float = 240.0) -> threading.Thread:
    """Call ``action`` (in a thread) once ``count`` chunk files are in ``out/results``; it
    records the files there when it acted."""
    def watch():
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            parts = list((out / "results").glob("part-*.parquet"))
            if len(parts) >= count:
                watch.parts = len(parts)
                action()
                return
            time.sleep(0.02)

    watch.parts = None
    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    thread.watch = watch
    return thread


_ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}
_QUIET = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": _ENV}


def _scheduler(tmp_path: Path, port: int = 0) -> tuple[subprocess.Popen, str]:
    """A ``dask scheduler`` on 127.0.0.1 and its address."""
    path = tmp_path / f"scheduler-{time.monotonic_ns()}.json"
    process = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                                "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
                                "--scheduler-file", str(path)], **_QUIET)
    deadline = time.monotonic() + 120
    while not path.exists():
        assert time.monotonic() < deadline and process.poll() is None
        time.sleep(0.05)
    time.sleep(0.2)
    return process, json.loads(path.read_text())["address"]


def _workers(address: str, count: int = 2) -> list[subprocess.Popen]:
    """``count`` single-threaded ``dask worker`` processes without a nanny (a killed one
    stays dead), once the scheduler has them all."""
    from distributed import Client

    processes = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                   "--nthreads", "1", "--host", "127.0.0.1", "--no-dashboard",
                                   "--no-nanny"], **_QUIET) for _ in range(count)]
    with Client(address, timeout=30) as client:
        client.wait_for_workers(count, timeout=120)
    return processes


def _kill(processes):
    for process in processes:
        process.send_signal(signal.SIGKILL)
    for process in processes:
        process.wait()


@pytest.mark.slow
def test_a_local_cluster_whose_workers_are_all_killed_finishes_the_serial_table(tmp_path):
    """Both workers of a local cluster killed at once: their nannies start new ones, and the
    chunks they held run again there (no scattered data dies with them)."""
    spec = _slow_spec(tmp_path)
    out = tmp_path / "local"
    killed = []

    def kill_workers():
        children = multiprocessing.active_children()  # the nannies' worker processes
        killed.extend(child.pid for child in children)
        for child in children:
            os.kill(child.pid, signal.SIGKILL)

    watcher = _after_chunks(out, 3, kill_workers)
    result = invoke("sweep", spec, "--out", out, "--workers", "2", "-q", "--no-plots")
    watcher.join(5)
    assert result.exit_code == 0, result.output
    assert len(killed) == 2 and watcher.watch.parts < 32  # killed mid-run
    assert json.loads((out / "manifest.json").read_text())["state"] == "done"
    assert read_table(out).equals(_serial_table(spec, tmp_path))


def _interrupted(result, spec, out, address, what):
    """Check the interrupted sweep's exit 4 and paragraph (``what`` happened, the chunks safe
    on disk); return the resume command it printed."""
    assert result.exit_code == 4, result.output
    text = " ".join(result.output.split())
    assert what in text and "Traceback" not in text
    done = len(list((out / "results").glob("part-*.parquet")))
    assert 2 <= done < 32 and f"{done} of 32 chunks are safe on disk" in text
    command = shlex.join(["wmrsim", "sweep", str(spec), "--out", str(out), "--scheduler",
                          address, "--no-plots", "--quiet", "--resume"])
    assert text.endswith(f"go on with: {command}")
    return command


@pytest.mark.slow
def test_a_cluster_without_workers_stops_with_exit_4_and_the_resume_command(tmp_path,
                                                                           monkeypatch):
    monkeypatch.setattr(cluster, "LOST_TIMEOUT", 3.0)
    spec = _slow_spec(tmp_path)
    out = tmp_path / "remote"
    scheduler, address = _scheduler(tmp_path)
    processes = [scheduler]
    try:
        workers = _workers(address)
        processes += workers
        watcher = _after_chunks(out, 2, lambda: _kill(workers))
        clock = time.monotonic()
        result = invoke("sweep", spec, "--out", out, "--scheduler", address, "-q",
                        "--no-plots")
        watcher.join(5)
        command = _interrupted(result, spec, out, address,
                               f"the Dask cluster at {address} has had no workers for 3 s")
        assert json.loads((out / "manifest.json").read_text())["state"] == "interrupted"
        assert time.monotonic() - clock < 200
        processes += _workers(address)
        result = invoke(*shlex.split(command)[1:])
        assert result.exit_code == 0, result.output
    finally:
        _stop(processes[::-1])
    assert read_table(out).equals(_serial_table(spec, tmp_path))


@pytest.mark.slow
def test_a_killed_scheduler_stops_the_sweep_with_exit_4_and_the_resume_command(tmp_path,
                                                                              monkeypatch):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT", 2.0)
    spec = _slow_spec(tmp_path)
    out = tmp_path / "remote"
    scheduler, address = _scheduler(tmp_path)
    processes = [scheduler]
    try:
        processes += _workers(address)
        watcher = _after_chunks(out, 2, lambda: _kill([scheduler]))
        result = invoke("sweep", spec, "--out", out, "--scheduler", address, "-q",
                        "--no-plots")
        watcher.join(5)
        command = _interrupted(result, spec, out, address,
                               f"the Dask scheduler at {address} is gone")
        _stop(processes[:0:-1])  # the old workers, then a new cluster at the same address
        port = int(address.rsplit(":", 1)[1])
        scheduler, again = _scheduler(tmp_path, port)
        processes = [scheduler]
        assert again == address
        processes += _workers(address)
        result = invoke(*shlex.split(command)[1:])
        assert result.exit_code == 0, result.output
    finally:
        _stop(processes[::-1])
    assert read_table(out).equals(_serial_table(spec, tmp_path))
