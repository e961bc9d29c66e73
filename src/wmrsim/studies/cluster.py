"""The Dask side of a sweep: the cluster it runs on, and the wait for its chunks.

:func:`backend` gives a Dask client of a new ``LocalCluster`` (``scheduler="local"``) or of
the scheduler at an address, refused where no Dask scheduler greets in
:data:`CONNECT_TIMEOUT` s; :func:`cluster_results` submits the chunks a few per worker at a
time and hands back each one's columns as it finishes.

Each task carries the sweep itself (a few kB), never a reference to data held by
workers, so a task whose workers died runs again on any other worker: Dask reschedules
what a dead worker held, and a chunk whose task was lost (its scheduler restarted) is
sent again, at most :data:`RETRIES` times. A cluster that stays without workers, or whose
scheduler is gone, for :data:`LOST_TIMEOUT` s stops the sweep with
:class:`SweepInterrupted`: the chunks written are kept for ``resume=True``. Before a local
cluster starts, a helper process loads (or compiles) the kernels into numba's disk cache,
so that the workers load them instead of each compiling its own.
"""

from __future__ import annotations

import contextlib
import os
import pickle
import socket
import struct
import subprocess
import sys
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text, quote
from wmrsim.studies.execute import run_chunk
from wmrsim.studies.spec import Sweep

#: Tasks in flight per worker: enough to keep each busy while results come back.
IN_FLIGHT = 2
#: Seconds to reach a Dask scheduler and hear its greeting (also each later connection's limit).
CONNECT_TIMEOUT = 10.0
#: Seconds a sweep waits for a cluster without workers, or for its lost scheduler, to come
#: back before it stops (:class:`SweepInterrupted`).
LOST_TIMEOUT = 60.0
#: Times a chunk whose task was lost (its scheduler gone and back) is sent again.
RETRIES = 3
#: Seconds between looks at the cluster while no chunk finishes.
POLL = 1.0
#: Seconds the helper process that fills the kernels' disk cache may take.
WARM_TIMEOUT = 600.0
#: The longest greeting a Dask scheduler sends (its handshake is about 60 bytes), bytes.
_GREETING = 2**16


class SweepInterrupted(ValueError):
    """A sweep stopped before its end because its Dask cluster is gone (its scheduler, or
    every worker for :data:`LOST_TIMEOUT` s); the chunks written are kept.

    Attributes
    ----------
    what : str
        What happened, in words.
    done, total : int
        Chunks finished (on disk, with ``out``) and in the sweep.
    out : Path or None
        The results folder (None: the table was kept in memory and is lost).
    """

    def __init__(self, what: str, done: int = 0, total: int = 0, out: Path | None = None
                 ) -> None:
        self.what, self.done, self.total, self.out = what, done, total, out
        kept = (f"{done} of {total} chunks are safe on disk in {out / 'results'} (the "
                "manifest says interrupted)") if out is not None else \
            f"{done} of {total} chunks were done, in memory only (no out folder): they are lost"
        super().__init__(f"{what}; {kept}")

    def __reduce__(self) -> tuple[Any, ...]:
        return type(self), (self.what, self.done, self.total, self.out)


@contextlib.contextmanager
def backend(scheduler: str, workers: int | None, timing: dict[str, float],
            sweep_: Sweep | None = None) -> Iterator[Any]:
    """A Dask client for ``scheduler`` (its start timed), or None for ``serial``; with
    ``sweep_``, a local cluster's workers find its kernels in numba's disk cache."""
    if scheduler == "serial":
        yield None
        return
    clock = time.perf_counter()
    helper = _start_warm_up(sweep_) if scheduler == "local" and sweep_ is not None else None
    try:
        with _client(scheduler, workers) as client:
            timing["cluster_start"] = time.perf_counter() - clock
            _end_warm_up(helper)
            timing["cache_warm_up"] = time.perf_counter() - clock
            yield client
    finally:
        _end_warm_up(helper)


@contextlib.contextmanager
def _client(scheduler: str, workers: int | None) -> Iterator[Any]:
    """A Dask client of a new local cluster, or of the scheduler at the address
    ``scheduler`` (refused, naming ``--scheduler``, where none answers: :func:`_greeting`)."""
    import dask
    from distributed import Client, LocalCluster

    timeouts = {"distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT}s"}
    if scheduler == "local":
        count = workers or os.cpu_count() or 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the dashboard's optional bokeh, port notices
            cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                                   dashboard_address=None, silence_logs=50,
                                   env={"NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"})
        try:
            with Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    _greeting(scheduler, CONNECT_TIMEOUT)
    with dask.config.set(timeouts):  # each connection of the client, and its reconnecting
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError, MemoryError) as error:
            raise ConfigError("--scheduler", scheduler, f"the address of a running Dask "
                              f"scheduler, e.g. tcp://host:8786, or local or serial ({error})"
                              ) from None
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):  # a scheduler gone: nothing to say goodbye to
                client.close(timeout=CONNECT_TIMEOUT)


def _greeting(address: str, timeout: float) -> None:
    """Refuse, naming ``--scheduler``, a ``tcp://`` address where no Dask scheduler answers
    within ``timeout`` s: nothing listening, a server that stays silent, or one that sends
    something other than a Dask handshake (whose first 8 bytes Dask would read as a frame
    length: junk there asks for exabytes). A scheduler greets first; its greeting is sent
    back, a valid handshake, so it logs nothing."""
    import msgpack
    from distributed.comm import parse_address
    from distributed.comm.addressing import parse_host_port

    expected = ("the address of a running Dask scheduler, which greets at once (what 'dask "
                "scheduler' prints, e.g. tcp://10.0.0.5:8786), or local or serial")
    scheme, location = parse_address(address)
    if scheme != "tcp":
        return  # (tls, ucx, ...: Dask's own connection, with its time-out, says what is wrong)
    try:
        host, port = parse_host_port(location)
    except (ValueError, TypeError):
        raise ConfigError("--scheduler", address, f"{expected}: a host and a port") from None
    if not isinstance(port, int) or not 1 <= port <= 65535:
        raise ConfigError("--scheduler", address, f"{expected}: a port from 1 to 65535")
    deadline, connected = time.monotonic() + timeout, False
    try:
        with socket.create_connection((host, port), timeout=timeout) as link:
            connected = True
            head = _receive(link, 8, deadline)
            size = struct.unpack("<Q", head)[0] if len(head) == 8 else 0
            if 16 <= size <= _GREETING:
                body = _receive(link, size, deadline)
            else:  # not a frame length: a few more of its bytes, to show what answered
                body = b""
                with contextlib.suppress(OSError):
                    body = _receive(link, 24, min(deadline, time.monotonic() + 0.2))
            hello = None
            with contextlib.suppress(Exception):  # anything but a handshake: refused below
                frames, first = struct.unpack_from("<QQ", body)
                hello = msgpack.unpackb(body[8 + 8 * frames:8 + 8 * frames + first])
            if not head:
                what = "which took the connection and closed it without a greeting"
            elif not (isinstance(hello, dict) and "python" in hello):
                what = (f"where something that is not a Dask scheduler answered: "
                        f"{quote((head + body)[:32])}")
            else:
                link.sendall(head + body)
                return
    except TimeoutError:
        what = f"which took the connection but said nothing in {timeout:g} s" if connected \
            else f"which did not answer in {timeout:g} s"
    except OSError as error:
        what = f"which cannot be reached ({error.strerror or error})"
    raise ConfigError("--scheduler", Text(f"{address}, {what}"), expected)


def _receive(link: socket.socket, size: int, deadline: float) -> bytes:
    """``size`` bytes from ``link`` by ``deadline`` (else TimeoutError), or those it sent
    before it closed."""
    data = b""
    while len(data) < size:
        link.settimeout(max(deadline - time.monotonic(), 1e-3))
        piece = link.recv(min(size - len(data), _GREETING))
        if not piece:
            break
        data += piece
    return data


def _warm(sweep: Sweep) -> None:
    """Load the kernels in a worker (what its first task would otherwise pay): two samples,
    so that the batch path compiles the signature of a chunk's calls (one robot's arrays are
    read-only views, a different signature)."""
    run_chunk(sweep, 0, min(2, sweep.samples))


def _start_warm_up(sweep: Sweep) -> subprocess.Popen[bytes] | None:
    """A helper process that loads the sweep's kernels, compiling them into numba's disk
    cache where they are not there yet, so the local workers load them from that cache
    (started with the cluster; the driver itself never imports numba). None where it
    cannot start: the workers then compile their own."""
    script = ("import pickle, sys\nfrom wmrsim.studies.cluster import _warm\n"
              "_warm(pickle.load(sys.stdin.buffer))\n")
    try:
        process = subprocess.Popen([sys.executable, "-c", script], stdin=subprocess.PIPE,
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                   env={**os.environ, "NUMBA_NUM_THREADS": "1",
                                        "OMP_NUM_THREADS": "1"})
    except OSError:
        return None
    try:
        with process.stdin:
            process.stdin.write(pickle.dumps(sweep))
    except OSError:  # it died at once: the workers compile their own
        pass
    return process


def _end_warm_up(process: subprocess.Popen[bytes] | None) -> None:
    """Wait for the helper of :func:`_start_warm_up` (it is stopped after
    :data:`WARM_TIMEOUT` s, or when the sweep is interrupted)."""
    if process is None:
        return
    try:
        process.wait(timeout=WARM_TIMEOUT)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()
    except BaseException:  # Ctrl-C: the helper goes with the sweep
        process.kill()
        process.wait()
        raise


def chunk_results(task: Callable[[Sweep, int], tuple[int, dict[str, np.ndarray]]],
                  sweep: Sweep, pending: list[int], client: Any, timing: dict[str, float]
                  ) -> Iterator[tuple[int, dict[str, np.ndarray]]]:
    """Each pending chunk's ``task(sweep, index)`` (its index and columns) as it finishes (in
    any order), on ``client``'s cluster (:func:`backend`); in this process when ``client`` is
    None.

    Each task carries the sweep (no scattered data that dies with its workers). A chunk
    whose task is lost (cancelled when the scheduler's connection dropped) is sent again,
    at most :data:`RETRIES` times; a cluster without workers or without its scheduler for
    :data:`LOST_TIMEOUT` s raises :class:`SweepInterrupted`.
    """
    if not pending:
        return
    if client is None:
        for index in pending:
            yield task(sweep, index)
        return
    from distributed.scheduler import KilledWorker

    clock = time.perf_counter()
    with contextlib.suppress(Exception):  # (only a head start: a failure shows in the tasks)
        client.run(_warm, sweep)
    timing["worker_warm_up"] = time.perf_counter() - clock
    queue, running = deque(pending), {}
    sent = dict.fromkeys(pending, 0)
    lost_since: float | None = None
    address = getattr(client.scheduler, "address", None) or "its address"
    while queue or running:
        count = _workers(client)
        if count:
            lost_since = None
            while queue and len(running) < IN_FLIGHT * count:
                index = queue.popleft()
                sent[index] += 1
                running[client.submit(task, sweep, index, pure=False)] = index
            timing.setdefault("submitted", time.perf_counter())
            done = _settled(list(running)) if running else []
        else:
            done = [future for future in running if future.status != "pending"]
            if not done:
                lost_since = lost_since or time.monotonic()
                if client.status in ("closing", "closed"):  # it tried CONNECT_TIMEOUT s
                    raise SweepInterrupted(_lost(address, None, CONNECT_TIMEOUT))
                if time.monotonic() - lost_since > LOST_TIMEOUT:
                    raise SweepInterrupted(_lost(address, count, LOST_TIMEOUT))
                time.sleep(0.1 if client.status == "connecting" else POLL)
        for future in done:
            index = running.pop(future)
            try:  # (a finished chunk whose worker died before it came is computed again:
                result = future.result(timeout=CONNECT_TIMEOUT)  # sent again after a while)
            except KilledWorker:
                raise SweepInterrupted(f"chunk {index} was running on each worker that died, "
                                       "as often as Dask allows (distributed.scheduler."
                                       "allowed-failures): too large for a worker's memory? "
                                       "(try a smaller chunk)") from None
            except (OSError, TimeoutError, *_cancelled()):
                if sent[index] > RETRIES:
                    raise SweepInterrupted(f"chunk {index} was lost {sent[index]} times, with "
                                           "its workers or its scheduler") from None
                queue.appendleft(index)  # sent again when the cluster has workers
                continue
            finally:
                future.release()
            yield result


def _lost(address: str, count: int | None, timeout: float) -> str:
    """What :class:`SweepInterrupted` says of a cluster gone: without workers (``count``
    0) or without its scheduler, for ``timeout`` s."""
    if count == 0:
        return f"the Dask cluster at {address} has had no workers for {timeout:g} s"
    return (f"the Dask scheduler at {address} is gone: its connection was lost and did not "
            f"come back in {timeout:g} s")


def _workers(client: Any) -> int | None:
    """The scheduler's workers now; None while the client has no scheduler to ask."""
    if client.status != "running":
        return None
    try:
        return len(client.scheduler_info()["workers"])
    except (OSError, TimeoutError, *_cancelled()):
        return None


def _cancelled() -> tuple[type[BaseException], ...]:
    """The errors of a future cancelled by Dask (asyncio's, and concurrent.futures')."""
    from asyncio import CancelledError
    from concurrent.futures import CancelledError as FutureCancelled

    return CancelledError, FutureCancelled


def _settled(futures: list[Any]) -> list[Any]:
    """The futures of ``futures`` done (finished, failed, cancelled), waiting at most
    :data:`POLL` s for the first."""
    from distributed import wait

    with contextlib.suppress(OSError, TimeoutError, *_cancelled()):  # (a cancelled one: done)
        wait(futures, timeout=POLL, return_when="FIRST_COMPLETED")
    return [future for future in futures if future.status != "pending"]
