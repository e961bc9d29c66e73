"""Running a sweep: chunks as Dask tasks, results as Parquet, resumable.

:func:`sweep` cuts the design into chunks of ``chunk`` samples and runs each
as one task (:func:`~wmrsim.studies.execute.run_chunk`):

* ``scheduler="local"`` (the default): a Dask ``LocalCluster`` of processes,
  one per core, single-threaded each (``NUMBA_NUM_THREADS=1``);
* ``scheduler="tcp://host:8786"``: an existing Dask cluster (``dask scheduler``
  and ``dask worker`` processes with wmrsim installed, or dask-jobqueue);
* ``scheduler="serial"``: every chunk in this process, one after the other.

Tasks are submitted a few per worker at a time, never all at once, so the
first results come while the rest wait in the design (no sample is made before
its chunk runs). With ``out``, each finished chunk is written by this process
to ``out/results/part-NNNNN.parquet`` — a temporary file, then a rename, so a
killed sweep leaves whole chunks or none — with the sweep's digest in the
file's metadata; ``resume=True`` skips the chunks whose files are there and
refuses a sweep whose digest changed. The table is the same whatever the
backend, the number of workers or the order in which chunks finish: each row
depends only on the design, its seed and its sample index.

The cluster itself — its start, the check of a scheduler's address, the kernels' warm-up,
the wait that sends lost chunks again and :class:`SweepInterrupted` — is
:mod:`wmrsim.studies.cluster`; this module keeps the sweep's folder, its manifest, the
chunks' bookkeeping and the table.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text, WmrsimWarning
from wmrsim.io.formats import atomic_write, refuse_inside_outputs
from wmrsim.sim.stepping import available_memory
from wmrsim.studies.cluster import SweepInterrupted, backend, chunk_results
from wmrsim.studies.execute import (
    ROWS_BUDGET,
    STATUSES,
    batch_save,
    run_chunk,
    vector_refusal,
)
from wmrsim.studies.spec import MAX_CHUNK, Sweep, load_sweep
from wmrsim.studies.tables import arrow_column, numpy_column

#: The most chunks of one sweep (a larger ``chunk`` for more samples): the manifest lists each.
MAX_CHUNKS = 10**5
#: How often (s) the manifest is rewritten while chunks finish.
MANIFEST_EVERY = 5.0
#: The file that says what a results folder holds.
MANIFEST = "manifest.json"
#: Bytes a worker's first chunk takes on top of its rows (what its first runs build and keep).
_FIRST_CALL = 32 * 2**20
_META = b"wmrsim.sweep"


def part_name(index: int) -> str:
    """The file of chunk ``index``: ``part-00042.parquet``."""
    return f"part-{index:05d}.parquet"


def chunk_bounds(samples: int, chunk: int, index: int) -> tuple[int, int]:
    """``(start, count)`` of chunk ``index``."""
    start = index * chunk
    return start, min(chunk, samples - start)


def chunk_table(sweep: Sweep, columns: dict[str, np.ndarray], index: int) -> Any:
    """A chunk's columns as an Arrow table, with what the resume check reads in its metadata."""
    import pyarrow as pa

    table = pa.table({name: arrow_column(values, STATUSES if name == "status" else None)
                      for name, values in columns.items()})
    start, count = chunk_bounds(sweep.samples, sweep.spec.chunk, index)
    meta = {"digest": sweep.digest, "index": index, "start": start, "count": count}
    return table.replace_schema_metadata({_META: json.dumps(meta).encode()})


def _finished(folder: Path, sweep: Sweep, chunks: int) -> dict[int, np.ndarray]:
    """The chunks whose files are whole and of this sweep, with their status counts; a
    file read in full, so a damaged one runs again (its chunk's file is then replaced)."""
    import pyarrow.parquet as pq

    done: dict[int, np.ndarray] = {}
    for index in range(chunks):
        path = folder / part_name(index)
        if not path.is_file():
            continue
        start, count = chunk_bounds(sweep.samples, sweep.spec.chunk, index)
        try:
            file = pq.ParquetFile(path)
            meta = json.loads(file.schema_arrow.metadata[_META])
            table = file.read()
        except Exception:  # a damaged or foreign file: that chunk runs again
            continue
        if meta != {"digest": sweep.digest, "index": index, "start": start, "count": count} \
                or table.num_rows != count or table.column_names != _column_names(sweep):
            continue
        done[index] = status_counts(numpy_column(table.column("status")))
    return done


def _column_names(sweep: Sweep) -> list[str]:
    """The columns of a chunk's file, in order."""
    return ["sample", *sweep.paths, *sweep.metrics, "status", "t_fail", "reason"]


def chunk_files(out: str | Path) -> list[Path]:
    """The chunk files of a sweep's folder ``out`` that its manifest counts, in order
    (whatever else lies in ``out/results``: a copy, a file of another sweep, is not read)."""
    out = Path(out)
    try:
        total = int(json.loads((out / MANIFEST).read_text(encoding="utf-8"))["chunks_total"])
    except (OSError, ValueError, KeyError, TypeError):
        raise ConfigError("out", str(out), "the folder of a sweep (wmrsim sweep --out), with "
                          "its manifest.json") from None
    return [path for path in (out / "results" / part_name(i) for i in range(total))
            if path.is_file()]


def status_counts(status: np.ndarray) -> np.ndarray:
    """How many samples have each of :data:`STATUSES`."""
    return np.array([(status == name).sum() for name in STATUSES], dtype=np.int64)


@dataclass(eq=False)
class Progress:
    """Counts kept while the sweep runs: what the progress bar and the manifest show.

    ``counts[i]`` holds chunk ``i``'s samples of each status (:data:`STATUSES`), -1 while
    it is not done; ``totals`` their sum over the chunks done.
    """

    chunks: int
    counts: np.ndarray = field(init=False)
    totals: np.ndarray = field(init=False)
    done: int = 0
    started: float = field(default_factory=time.perf_counter)
    first_result: float | None = None

    def __post_init__(self) -> None:
        self.counts = np.full((self.chunks, len(STATUSES)), -1, dtype=np.int64)
        self.totals = np.zeros(len(STATUSES), dtype=np.int64)

    def add(self, index: int, counts: np.ndarray, *, resumed: bool = False) -> None:
        """Chunk ``index`` done with these status counts (``resumed``: found on disk)."""
        if self.first_result is None and not resumed:
            self.first_result = time.perf_counter()
        self.counts[index] = counts
        self.totals += counts
        self.done += 1

    def count(self, status: str) -> int:
        return int(self.totals[STATUSES.index(status)])


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version(), "machine": platform.machine()}
    for name in ("wmrsim", "numpy", "scipy", "numba", "dask", "distributed", "pyarrow",
                 "SALib"):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def write_manifest(out: Path, sweep: Sweep, progress: Progress, state: str,
                   timing: dict[str, float]) -> None:
    """``out/manifest.json``: the resolved sweep, its digest, versions and every chunk."""
    done = np.flatnonzero(progress.counts[:, 0] >= 0)
    chunks = [{"index": int(i), **dict(zip(STATUSES, progress.counts[i].tolist(), strict=True))}
              for i in done]  # chunk i is results/part_name(i), its rows from i * chunk
    manifest = {
        "state": state, "digest": sweep.digest, "spec": sweep.spec.model_dump(mode="json"),
        "base": sweep.raw, "samples": sweep.samples, "chunk": sweep.spec.chunk,
        "chunks_total": progress.chunks, "chunks_done": progress.done,
        "parameters": list(sweep.paths), "metrics": list(sweep.metrics),
        "status": {name: progress.count(name) for name in STATUSES},
        "timing_s": {key: value for key, value in timing.items() if key != "submitted"},
        "versions": _versions(), "chunks": chunks,
    }
    with atomic_write(out / MANIFEST) as stream:
        stream.write(json.dumps(manifest, indent=1, default=str, allow_nan=False))


def _check_out(out: Any, sweep: Sweep, resume: bool) -> Path:
    """``out`` as a path, refused (nothing is made yet) when it is a file, or a folder that
    holds another sweep, this one without ``resume``, or files without a sweep's manifest."""
    if not isinstance(out, str | os.PathLike) or not str(out):
        raise ConfigError("--out", Text(repr(out)), "a folder path for the results")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "a folder for the results (this is a file)")
    try:  # never inside a run, an export, another sweep ... (io.formats' one rule)
        refuse_inside_outputs(out)
    except ConfigError as error:
        raise ConfigError("--out", error.value, error.expected) from None
    manifest = out / MANIFEST
    if manifest.exists():
        try:
            digest = json.loads(manifest.read_text(encoding="utf-8"))["digest"]
        except (OSError, ValueError, KeyError, TypeError):
            raise ConfigError("--out", Text(f"{manifest}, which cannot be read"),
                              "a sweep's manifest: delete it and --resume to go on with the "
                              "chunk files (each carries the sweep's digest), or a new folder"
                              ) from None
        if not resume:
            raise ConfigError("--out", str(out), "a new folder, or --resume to go on with the "
                              "sweep it holds (nothing there is overwritten)")
        if digest != sweep.digest:
            raise ConfigError("--resume", Text(f"a sweep whose spec changed (digest "
                                               f"{str(digest)[:12]} in {manifest}, "
                                               f"{sweep.digest[:12]} now)"),
                              "the sweep file, base scenario, the files it reads and wmrsim "
                              "as they were, or a new --out folder for the changed sweep")
    elif out.exists():
        try:
            foreign = any(entry.name not in ("results", ".lock") for entry in out.iterdir())
        except OSError as error:
            raise ConfigError("--out", str(out), f"a folder that can be read ({error.strerror})"
                              ) from None
        if foreign:
            raise ConfigError("--out", str(out), "an empty or new folder (this one holds files "
                              "but no manifest.json of a sweep)")
    return out


def _make_folder(out: Path) -> None:
    """``out/results``, made (an error naming ``--out`` when it cannot be)."""
    try:
        (out / "results").mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ConfigError("--out", str(out), f"a folder that can be written ({error.strerror})"
                          ) from None


@contextlib.contextmanager
def _locked(out: Path) -> Iterator[None]:
    """Hold ``out/.lock`` while the sweep writes there: a second sweep into the same folder
    is refused (the lock goes with the process, also when it is killed). Where the system
    has no ``fcntl`` (Windows), nothing is locked."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(out / ".lock", "a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise ConfigError("--out", str(out), "a folder no other sweep is writing into "
                              "(one is running there now)") from None
        yield


def chunk_memory(sweep: Sweep, count: int | None = None) -> tuple[float, float]:
    """Bytes one chunk of ``count`` samples (default the sweep's ``chunk``) takes at its
    peak in a worker and in the driver (the process that writes it).

    A table row holds ``c = D + M + 4`` numbers (``sample``, the D parameters, the M
    metrics, ``t_fail``, and the pointers of ``status`` and ``reason``). A worker holds
    ``8 c`` bytes a row four times over (its columns and their pickle), ``64 D`` for the
    design's rows and their temporaries and, on the batch path, ``8 * 48 +
    BYTES_PER_ROBOT`` for the batch arrays and the robots, plus ``3 * ROWS_BUDGET`` when
    that path keeps every row of the runs, and :data:`_FIRST_CALL` for what its first
    runs build and keep. The driver holds ``8 c`` five times over (the pickle, the
    columns, the Arrow table, Parquet's pages).
    """
    from wmrsim.sim.batch import BYTES_PER_ROBOT
    from wmrsim.sim.stepping import TimeGrid

    count = min(sweep.spec.chunk, sweep.samples) if count is None else count
    row = 8.0 * (len(sweep.paths) + len(sweep.metrics) + 4)
    worker = _FIRST_CALL + count * (4 * row + 64 * len(sweep.paths))
    if not vector_refusal(sweep):
        options = sweep.base.simulation
        grid = TimeGrid.build(options.duration, options.dt, options.output_dt, ())
        worker += count * (8 * 48 + BYTES_PER_ROBOT)
        if batch_save(sweep.metrics, grid) == "every":
            worker += 3 * ROWS_BUDGET
    return worker, 5 * row * count


def _check_chunk_memory(sweep: Sweep, scheduler: str, workers: int | None) -> None:
    """Refuse, naming ``chunk``, a chunk whose copies held at once on this machine (one per
    local worker and the driver's; one when serial; the driver's for a remote cluster)
    would take more than half the memory available."""
    processes = (workers or os.cpu_count() or 1) if scheduler == "local" else \
        (1 if scheduler == "serial" else 0)
    count = min(sweep.spec.chunk, sweep.samples)
    worker, driver = chunk_memory(sweep, count)
    needed = processes * worker + driver
    limit = available_memory() / 2
    if needed <= limit:
        return
    fixed = processes * (chunk_memory(sweep, 0)[0])
    per_sample = (needed - fixed) / count
    largest = int(max(1.0, (limit - fixed) / per_sample))
    where = {"local": f"{processes} workers and the driver",
             "serial": "this process"}.get(scheduler, "the driver")
    raise ConfigError("chunk", Text(f"{sweep.spec.chunk:,}: a chunk of {count:,} samples held "
                                    f"by {where} takes {needed / 2**30:.3g} GiB"),
                      f"less than {limit / 2**30:.3g} GiB (half the memory available): a "
                      f"chunk of at most {largest:,} samples (chunk: {largest}) in the sweep "
                      "file" + (", or fewer --workers" if scheduler == "local" else ""))


def _chunk_task(sweep: Sweep, index: int) -> tuple[int, dict[str, np.ndarray]]:
    """One Dask task: chunk ``index`` of the sweep."""
    start, count = chunk_bounds(sweep.samples, sweep.spec.chunk, index)
    return index, run_chunk(sweep, start, count)


def sweep(spec: str | Path | dict[str, Any] | Sweep, out: str | Path | None = None, *,
          scheduler: str = "local", workers: int | None = None, resume: bool = False,
          return_table: bool = True, progress: bool = False) -> Any:
    """Run a sweep (a sweep file, a mapping in its schema, or a :class:`Sweep`).

    Parameters
    ----------
    out : path, optional
        A folder for ``results/part-NNNNN.parquet`` and ``manifest.json`` (the
        command line's ``--out``); None keeps the results in memory only.
    scheduler : {"local", "serial"} or str
        Where the chunks run (see the module's docstring): a local cluster of
        processes, this process, or the address of a Dask scheduler.
    workers : int, optional
        Workers of the local cluster (default one per core).
    resume : bool
        Skip the chunks already in ``out`` (the sweep must be the same).
    return_table : bool
        Return the table as a pandas DataFrame (sorted by ``sample``); it takes
        about ``8 * samples * (parameters + metrics + 3)`` bytes on top of
        what runs. False returns None: the table stays on disk in ``out``.
    progress : bool
        A progress bar on stderr: chunks, samples/s, time left, failures.

    Returns
    -------
    pandas.DataFrame or None
        Columns ``sample``, each parameter by its key path, each metric,
        ``status`` (ok, diverged, refused), ``t_fail`` (s, diverged samples)
        and ``reason``.

    Raises
    ------
    ConfigError
        For bad arguments or sweeps, a ``scheduler`` where no Dask scheduler
        answers in :data:`~wmrsim.studies.cluster.CONNECT_TIMEOUT` s, and a ``chunk`` whose copies
        (:func:`chunk_memory`) would take more than half the memory available.
    SweepInterrupted
        When the cluster is gone mid-run (its scheduler, or every worker for
        :data:`~wmrsim.studies.cluster.LOST_TIMEOUT` s): the chunks written are kept for
        ``resume``.
    """
    if scheduler != "serial" and scheduler != "local" and "://" not in str(scheduler):
        raise ConfigError("--scheduler", scheduler, "local, serial, or the address of a Dask "
                          "scheduler such as tcp://10.0.0.5:8786")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or not 1 <= workers <= 4096):
        raise ConfigError("--workers", workers, "a whole number of workers from 1 to 4096")
    if workers is not None and workers * WORKER_BYTES > available_memory() / 2:
        raise ConfigError("--workers", workers, f"at most {fitting_workers()} workers: each "
                          f"local worker process takes about {WORKER_BYTES / 1e6:.0f} MB, "
                          "and half the available memory is all a sweep may take")
    if workers is not None and scheduler != "local":
        raise ConfigError("--workers", workers, "no --workers beside --scheduler "
                          f"{scheduler}: only a local cluster is started here")
    if out is None and resume:
        raise ConfigError("resume", True, "an out folder to resume from (or resume=False)")
    if out is None and not return_table:
        raise ConfigError("return_table", False, "True, or an out folder to keep the table in")
    sweep_ = spec if isinstance(spec, Sweep) else load_sweep(spec)
    chunks = math.ceil(sweep_.samples / sweep_.spec.chunk)
    if chunks > MAX_CHUNKS:
        most = MAX_CHUNKS * MAX_CHUNK
        raise ConfigError("chunk", sweep_.spec.chunk, f"a larger chunk: {sweep_.samples:,} "
                          f"samples would make {chunks:,} chunks (at most {MAX_CHUNKS:,})"
                          if sweep_.samples <= most else f"fewer samples: {sweep_.samples:,} "
                          f"is more than one sweep runs ({MAX_CHUNKS:,} chunks of at most "
                          f"{MAX_CHUNK:,})")
    _check_chunk_memory(sweep_, scheduler, workers)
    out = None if out is None else _check_out(out, sweep_, resume)
    timing: dict[str, float] = {}
    with backend(scheduler, workers, timing, sweep_) as client, \
            contextlib.ExitStack() as stack:
        if out is not None:
            _make_folder(out)
            stack.enter_context(_locked(out))
        return _run(sweep_, out, resume, client, timing, return_table, progress)


def _run(sweep_: Sweep, out: Path | None, resume: bool, client: Any, timing: dict[str, float],
         return_table: bool, progress: bool) -> Any:
    """The chunks of :func:`sweep` run (``client``: where) and written into ``out``."""
    chunks = math.ceil(sweep_.samples / sweep_.spec.chunk)
    state = Progress(chunks)
    folder = None if out is None else out / "results"
    memory: dict[int, Any] = {}
    for stale in [] if folder is None else folder.glob(".part-*.tmp"):  # a killed run's
        with contextlib.suppress(OSError):  # half-written chunks (this run holds the lock)
            stale.unlink()
    if folder is not None and resume:
        for index, counts in _finished(folder, sweep_, chunks).items():
            state.add(index, counts, resumed=True)
    if folder is not None:
        write_manifest(out, sweep_, state, "running", timing)
    pending = np.flatnonzero(state.counts[:, 0] < 0).tolist()
    bar = _bar(state, progress)
    written = time.perf_counter()
    try:
        for index, columns in chunk_results(_chunk_task, sweep_, pending, client, timing):
            table = chunk_table(sweep_, columns, index)
            if folder is not None:
                import pyarrow.parquet as pq

                with atomic_write(folder / part_name(index), "wb") as stream:
                    pq.write_table(table, stream)
            else:
                memory[index] = table
            state.add(index, status_counts(columns["status"]))
            bar(len(columns["status"]))
            if folder is not None and time.perf_counter() - written > MANIFEST_EVERY:
                write_manifest(out, sweep_, state, "running", timing)
                written = time.perf_counter()
    except SweepInterrupted as error:  # a lost cluster: what is on disk, and where
        if folder is not None:
            write_manifest(out, sweep_, state, "interrupted", timing)
        raise SweepInterrupted(error.what, state.done, chunks, out) from None
    except BaseException:  # Ctrl-C, a signal: the chunks written are kept
        if folder is not None:
            write_manifest(out, sweep_, state, "interrupted", timing)
        raise
    finally:
        bar(None)
    # from the first task submitted (the sweep's start when serial) to the last chunk written
    submitted = timing.pop("submitted", state.started)
    timing["run"] = time.perf_counter() - submitted
    if state.first_result is not None:
        timing["first_result"] = state.first_result - submitted
    if folder is not None:
        write_manifest(out, sweep_, state, "done", timing)
    failed = state.count("diverged") + state.count("refused")
    if failed:
        warnings.warn(f"{failed} of {sweep_.samples} samples failed ({state.count('diverged')} "
                      f"diverged, {state.count('refused')} refused): their rows say why "
                      "(status, reason, t_fail)", WmrsimWarning, stacklevel=3)
    if not return_table:
        return None
    return read_table(out) if out is not None else _concat(memory)


def _concat(tables: dict[int, Any]) -> Any:
    import pyarrow as pa

    table = pa.concat_tables([tables[i] for i in sorted(tables)])
    return table.to_pandas()


def read_table(out: str | Path) -> Any:
    """The table of a sweep's folder (what ``--out`` names), sorted by ``sample``: its chunk
    files that the manifest counts (:func:`chunk_files`), as a pandas DataFrame."""
    import pyarrow.parquet as pq

    parts = chunk_files(out)
    if not parts:
        raise ConfigError("out", str(out), "a sweep's folder with chunk files in results/ "
                          "(what wmrsim sweep --out writes)")
    frame = pq.ParquetDataset(parts).read().to_pandas()
    return frame.sort_values("sample", kind="stable").reset_index(drop=True)


#: A local worker process's own memory (Python, NumPy, Dask, the kernels), bytes.
WORKER_BYTES = 300e6


def fitting_workers() -> int:
    """The most local workers whose processes take at most half the available memory."""
    return max(1, int(available_memory() / 2 // WORKER_BYTES))


def _bar(state: Progress, show: bool) -> Callable[[int | None], None]:
    """A rich progress bar on stderr (chunks, samples/s, time left, failures), or nothing
    (asked for none, or stderr is not a terminal: a log gets no bar): call it with each
    chunk's rows as it is done, and None at the end."""
    from rich.console import Console

    if not show or not Console(stderr=True).is_terminal:
        return lambda rows: None
    from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeRemainingColumn
    from rich.progress import Progress as Bar

    bar = Bar(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("chunks"),
              TextColumn("{task.fields[rate]}"), TimeRemainingColumn(),
              TextColumn("{task.fields[failed]}"), console=Console(stderr=True), transient=False)
    task = bar.add_task("sweep", total=state.chunks, completed=state.done, rate="",
                        failed="")
    bar.start()
    clock = time.perf_counter()
    counted = [0]

    def update(rows: int | None) -> None:
        if rows is None:
            bar.stop()
            return
        counted[0] += rows
        rate = counted[0] / max(time.perf_counter() - clock, 1e-9)
        failed = state.count("diverged") + state.count("refused")
        bar.update(task, completed=state.done, rate=f"{rate:,.0f} samples/s",
                   failed=f"{failed} failed" if failed else "")

    return update
