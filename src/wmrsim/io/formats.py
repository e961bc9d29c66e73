"""Every file wmrsim writes, each with its reader beside it.

- Tables: CSV with one header line and full-precision numbers
  (:func:`write_table`, :func:`read_table`; :func:`read_input_table` for
  input tables such as ``t,Fx,Fy,Mz``).
- Trajectories: ``trajectory.csv`` (the columns of
  :attr:`~wmrsim.sim.trajectory.Trajectory.columns`) or a lossless ``.npz``
  (:func:`write_trajectory`, :func:`read_trajectory`; :func:`load_run` for a
  run folder).
- Records: JSON objects such as ``run.json`` (:func:`write_json`,
  :func:`read_json`; :class:`RunRecord` for the run record).
- Documents: YAML or JSON files such as scenarios (:func:`read_document`, in
  :mod:`wmrsim.io.documents`).
- Output folders and the one rule for a file a command writes at a user's path
  (:func:`owned_target`, :func:`staged_folder`).

Every write goes through :func:`~wmrsim.io.paths.atomic_write`: a file is replaced
only once its new content is complete, so a failure leaves the old file untouched.
Every read refuses what it cannot use with a :class:`~wmrsim.errors.ConfigError`
naming the file and the problem.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from wmrsim.errors import ConfigError, Text, quote

# the paths and documents modules were part of this one: their names are still here
from wmrsim.io.documents import (  # noqa: F401
    MAX_DOCUMENT_BYTES,
    MAX_DOCUMENT_DEPTH,
    MAX_DOCUMENT_NODES,
    read_document,
)
from wmrsim.io.paths import (  # noqa: F401
    atomic_write,
    existing_file,
    has_mark,
    path_kind,
    read_text,
    writable_target,
)
from wmrsim.physics.robot import Robot
from wmrsim.sim.inputs import Schedule
from wmrsim.sim.trajectory import CSV_COLUMNS, Trajectory

#: Largest input table read, in bytes (a long measured signal fits).
MAX_TABLE_BYTES = 64_000_000
#: Largest trajectory or other output table read back (report, compare), in bytes.
MAX_OUTPUT_BYTES = 500_000_000
#: The run record's file name in a run folder.
RUN_RECORD = "run.json"
#: The trajectory's file name in a run folder.
TRAJECTORY_CSV = "trajectory.csv"


# ---------------------------------------------------------------- tables


def write_table(path: str | Path, table: np.ndarray, columns: Sequence[str]) -> Path:
    """Write ``table`` (rows, len(columns)) as CSV with a header, full precision, atomically."""
    path = Path(path)
    with atomic_write(path) as stream:
        np.savetxt(stream, table, delimiter=",", header=",".join(columns), comments="",
                   fmt="%.17g")
    return path


#: A table cell as NumPy reads it: a plain decimal number (no quotes, no ``1_000``).
_NUMBER_CELL = re.compile(r"\s*[+-]?((\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|nan|inf|infinity)\s*",
                          re.IGNORECASE)


def _bad_row(path: Path, text: str, header: tuple[str, ...]) -> ConfigError:
    """The error for the first data row that is not ``len(header)`` plain numbers, cells
    split at commas as the reader splits them (a quoted or ``1_0`` cell is named too)."""
    rows = [line for line in text.splitlines() if line.strip()]
    for number, line in enumerate(rows[1:], start=1):
        cells = line.split(",")
        if len(cells) != len(header) or not all(_NUMBER_CELL.fullmatch(c) for c in cells):
            return ConfigError("file", f"{path}, data row {number}: {line!r}",
                               f"{len(header)} plain numbers per row ({','.join(header)}), "
                               "without quotes or digit separators")
    return ConfigError("file", str(path), f"rows of {len(header)} numbers below the header")


def read_table(path: str | Path, columns: Sequence[str] | None = None,
               what: str = "CSV table", max_bytes: int = MAX_OUTPUT_BYTES,
               starts: Sequence[str] = ()) -> tuple[tuple[str, ...], np.ndarray]:
    """Read a table written by :func:`write_table`: its header and its rows (rows, columns).

    With ``columns`` the header must be exactly those names; with ``starts``
    it must begin with them (checked before any row is read). Blank lines are
    skipped; a file over ``max_bytes``, a cell that is not a number, a row of
    the wrong length or a file that is not UTF-8 text is an error naming the
    file and the row.
    """
    text = read_text(path, what, max_bytes)
    first = text.lstrip().partition("\n")[0]
    header = tuple(cell.strip() for cell in next(csv.reader([first]), []))
    if columns is not None and header != tuple(columns):
        raise ConfigError("file", f"{path} with header {','.join(header)!r}",
                          f"the header {','.join(columns)}")
    if not header or not all(header):
        raise ConfigError("file", str(path), f"a header line of column names ({what})")
    separator = next((mark for mark in ";\t|" if len(header) == 1 and mark in header[0]),
                     None)
    if separator is not None:  # one "column" holding them all: another separator
        raise ConfigError("file", f"{path} with header {header[0][:80]!r}", f"comma-separated "
                          f"values ({what}); this file separates them with {separator!r} "
                          "(save it as CSV with commas)")
    if header[: len(starts)] != tuple(starts):
        raise ConfigError("file", f"{path} with header {','.join(header)!r}",
                          f"a {what} whose header starts {','.join(starts)}")
    try:
        with warnings.catch_warnings():  # an empty table is judged by the caller
            warnings.simplefilter("ignore", UserWarning)
            data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, ndmin=2,
                              dtype=float)
    except ValueError:
        raise _bad_row(Path(path), text, header) from None
    if data.size == 0:
        data = np.empty((0, len(header)))
    if data.shape[1] != len(header):
        raise _bad_row(Path(path), text, header)
    return header, data


def read_input_table(path: str | Path, channels: Sequence[str], what: str) -> Schedule:
    """A table input (linear interpolation in time) from a CSV file with header ``t,<channels>``.

    ``channels`` are the column names after ``t`` (e.g. ``Fx,Fy,Mz``, or
    ``tau_w_1 .. tau_w_n`` for wheel torques) and ``what`` their units.
    """
    columns = ("t", *channels)
    _, data = read_table(path, columns, f"CSV file with columns {','.join(columns)}",
                         MAX_TABLE_BYTES)
    try:
        return Schedule.table(data[:, 0], data[:, 1:], len(channels), what)
    except ConfigError as error:
        column = "column t" if error.path == "times" else f"columns {','.join(channels)}"
        raise ConfigError("file", f"{path}, {column}", error.expected) from None


# ---------------------------------------------------------------- trajectories


def write_trajectory(trajectory: Trajectory, path: str | Path, format: str | None = None) -> Path:
    """Write a trajectory as CSV (its :meth:`~Trajectory.table`) or, for ``.npz``, losslessly.

    ``format`` is ``"csv"`` or ``"npz"``; by default the suffix decides
    (``.npz``, else CSV). The ``.npz`` holds the arrays, the extras and the
    metadata (robot, method, status, warnings) as JSON.
    """
    path = Path(path)
    format = format or ("npz" if path.suffix == ".npz" else "csv")
    if format == "csv":
        return write_table(path, trajectory.table(), trajectory.columns)
    if format != "npz":
        raise ConfigError("format", format, "'csv' or 'npz'")
    with atomic_write(path, "wb") as stream:
        np.savez(stream, t=trajectory.t, eta=trajectory.eta, zeta=trajectory.zeta,
                 zeta_dot=trajectory.zeta_dot, tau=trajectory.tau,
                 metadata=np.array(json.dumps(trajectory.metadata())),
                 **{f"extra:{key}": value for key, value in trajectory.extra.items()})
    return path


def _check_times(path: Path, t: np.ndarray) -> None:
    """A trajectory file holds at least one row, at finite, increasing times."""
    if t.size == 0:
        raise ConfigError("file", str(path), "a trajectory with at least one data row")
    if not np.all(np.isfinite(t)):
        row = int(np.argmax(~np.isfinite(t))) + 1
        raise ConfigError("file", f"{path}, column t, data row {row}", "finite times (s)")
    if t.size > 1 and not np.all(np.diff(t) > 0):
        row = int(np.argmax(np.diff(t) <= 0)) + 2
        raise ConfigError("file", f"{path}, column t, data row {row}",
                          "increasing times (s), one row per stored step")


def _check_npz_members(path: Path, expected: str) -> None:
    """Read each array's header (shape and type) before any data: a small archive that
    declares gigabytes (a zip bomb), object arrays or complex numbers are refused unread."""
    import zipfile

    total = 0
    with zipfile.ZipFile(path) as archive:
        for info in archive.infolist():
            with archive.open(info) as member:
                version = np.lib.format.read_magic(member)
                read = (np.lib.format.read_array_header_1_0 if version == (1, 0)
                        else np.lib.format.read_array_header_2_0)
                shape, _, dtype = read(member)
            name = info.filename.removesuffix(".npy")
            text = name == "metadata"
            if dtype.hasobject or dtype.kind not in ("U" if text else "fiu"):
                raise ConfigError("file", f"{path}, array {name!r}", f"{expected}: "
                                  f"{'text' if text else 'real numbers'}, not {dtype}")
            total += int(np.prod(shape, dtype=float)) * dtype.itemsize
            if total > MAX_OUTPUT_BYTES:
                raise ConfigError("file", Text(f"{path}, declaring over {total:,} bytes"),
                                  f"{expected} of at most {MAX_OUTPUT_BYTES:,} bytes unpacked")


def _read_npz(path: Path) -> Trajectory:
    """A trajectory from the ``.npz`` of :func:`write_trajectory`; anything else names the file."""
    import zipfile

    expected = "a .npz trajectory written by wmrsim (Trajectory.save or write_trajectory)"
    try:
        size = path.stat().st_size
        if size > MAX_OUTPUT_BYTES:
            raise ConfigError("file", Text(f"{path} ({size:,} bytes)"),
                              f"{expected} of at most {MAX_OUTPUT_BYTES:,} bytes")
        with path.open("rb") as stream:
            if stream.read(4) != b"PK\x03\x04":
                raise ConfigError("file", str(path), f"{expected}; this is not a zip archive")
        _check_npz_members(path, expected)
        with np.load(path, allow_pickle=False) as data:
            missing = [k for k in ("t", "eta", "zeta", "zeta_dot", "tau", "metadata")
                       if k not in data.files]
            if missing:
                raise ConfigError("file", str(path), f"{expected}; it has no {', '.join(missing)}")
            arrays = {key: np.asarray(data[key], dtype=float)
                      for key in ("t", "eta", "zeta", "zeta_dot", "tau")}
            extra = {key.removeprefix("extra:"): np.asarray(data[key], dtype=float)
                     for key in data.files if key.startswith("extra:")}
            meta = json.loads(str(data["metadata"]))
    except ConfigError:
        raise
    except (OSError, ValueError, TypeError, zipfile.BadZipFile, EOFError, RecursionError,
            MemoryError) as error:
        raise ConfigError("file", str(path), f"{expected} ({quote(str(error))})") from None
    known = {"robot", "method", "frame", "status", "message", "warnings", "name"}
    if not isinstance(meta, dict) or not set(meta) <= known \
            or not isinstance(meta.get("robot", {}), dict):
        raise ConfigError("file", f"{path}, metadata", f"{expected}: a JSON object with keys "
                          f"among {', '.join(sorted(known))}")
    for key in known - {"robot", "warnings"}:
        if not isinstance(meta.get(key, ""), str):
            raise ConfigError("file", f"{path}, metadata {key!r}", f"{expected}: a string")
    warnings_ = meta.get("warnings", [])
    if not isinstance(warnings_, list) or not all(isinstance(w, str) for w in warnings_):
        raise ConfigError("file", f"{path}, metadata 'warnings'", f"{expected}: strings")
    try:
        robot = Robot(**meta.pop("robot", {}))
        trajectory = Trajectory(**arrays, robot=robot, extra=extra,
                                **{**meta, "warnings": tuple(warnings_)})
    except (ConfigError, TypeError) as error:
        raise ConfigError("file", str(path), f"{expected} ({quote(str(error))})") from None
    _check_times(path, trajectory.t)
    return trajectory


def read_trajectory(path: str | Path) -> Trajectory:
    """Read a trajectory written by :func:`write_trajectory` (``.npz`` or ``.csv``).

    A CSV file carries no metadata: the robot is the lecture's default and the
    name is the file's stem. A file without a data row, with times that are
    not finite and increasing, or that wmrsim did not write is a
    :class:`~wmrsim.errors.ConfigError` naming it.
    """
    path = existing_file(path, ".npz or .csv trajectory file")
    if path.suffix == ".npz":
        return _read_npz(path)
    header, table = read_table(path, what="trajectory CSV file", starts=CSV_COLUMNS)
    _check_times(path, table[:, 0])
    names = header[len(CSV_COLUMNS):]
    duplicated = sorted({name for name in names if names.count(name) > 1})
    if duplicated:
        raise ConfigError("file", f"{path}, column {duplicated[0]!r}", "each column name once")
    extra = {name: table[:, len(CSV_COLUMNS) + k] for k, name in enumerate(names)}
    try:
        return Trajectory(table[:, 0], table[:, 1:4], table[:, 4:7], table[:, 7:10],
                          table[:, 10:13], name=path.stem, extra=extra)
    except ConfigError as error:
        raise ConfigError("file", str(path), f"a trajectory CSV ({error})") from None


def load_run(source: str | Path) -> Trajectory:
    """A trajectory from a run folder (its ``trajectory.csv``) or a ``.csv`` / ``.npz`` file.

    The trajectory is named after the file, or after the folder for a run folder.
    """
    expected = "a run folder with trajectory.csv, or a .csv or .npz trajectory file"
    path = Path(source)
    if path_kind(path, "run", expected) == "folder":
        path = path / TRAJECTORY_CSV
    if path_kind(path, "run", expected) != "file":
        raise ConfigError("run", str(source), expected)
    trajectory = read_trajectory(path)
    name = trajectory.name if trajectory.name not in ("", "trajectory") else Path(source).name
    return Trajectory(trajectory.t, trajectory.eta, trajectory.zeta, trajectory.zeta_dot,
                      trajectory.tau, robot=trajectory.robot, method=trajectory.method,
                      name=name, extra=trajectory.extra)


# ---------------------------------------------------------------- output folders

#: Files of a run folder (``wmrsim run``, then ``wmrsim report``): what replacing one may delete.
RUN_FILES = re.compile(r"^(run\.json|trajectory\.csv|tracking\.csv|report\.html|"
                       r"(states|path|inputs|energy|tracking)\.(png|svg|pdf)|"
                       r"animation\.(gif|mp4))$")
#: The record and the files of a comparison folder (``wmrsim compare``).
COMPARE_RECORD = "compare.json"
COMPARE_FILES = re.compile(r"^compare\.(json|png)$")
#: The record of an inverse-dynamics folder.
INVERSE_RECORD = "inverse.json"
#: Files of an inverse-dynamics folder (``wmrsim inverse``).
INVERSE_FILES = re.compile(r"^(inverse\.json|required_wrench\.(csv|png)|wheel_torques\.csv)$")
#: The record and the files of an identification folder (``wmrsim identify``).
IDENTIFY_RECORD = "identification.json"
IDENTIFY_FILES = re.compile(r"^(identification\.json|identified\.yaml|resimulation\.png)$")
#: The record and the files of an excitation folder (``wmrsim excite``).
EXCITE_RECORD = "excitation.json"
EXCITE_FILES = re.compile(r"^excitation\.(json|yaml|csv)$")


#: A staging folder older than this (s) is abandoned, whatever its process.
STALE_AFTER = 24 * 3600.0


def _abandoned(folder: Path) -> bool:
    """Whether the run that owned ``folder`` (named ``...-PID``) has ended.

    On POSIX the process is asked (signal 0); elsewhere (Windows, where
    ``os.kill`` would end the process) a folder counts as abandoned after a day.
    """
    try:
        if time.time() - folder.stat().st_mtime > STALE_AFTER:
            return True
    except OSError:
        return False
    pid = folder.name.rsplit("-", 1)[-1]
    if os.name != "posix" or not pid.isdigit():
        return False
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except OSError:  # it exists but is not ours to signal
        return False
    return False


def _tidy(target: Path) -> None:
    """Finish what a killed run left beside ``target``: its staging folder, a half-done swap."""
    import shutil

    for stale in target.parent.glob(f".{target.name}.staging-*"):
        if _abandoned(stale):
            shutil.rmtree(stale, ignore_errors=True)
    previous = sorted(target.parent.glob(f".{target.name}.previous-*"))
    if previous and not target.exists():  # killed between the two renames: put it back
        os.replace(previous[-1], target)
        previous = previous[:-1]
    for leftover in previous:
        if _abandoned(leftover):
            shutil.rmtree(leftover, ignore_errors=True)


def _is_record(path: Path) -> bool:
    """Whether ``path`` is a wmrsim folder's record (a readable JSON object listing outputs)."""
    try:
        return path.is_file() and _listed_outputs(path) is not None
    except OSError:
        return False


def output_path(out: str | Path | None, default: Path) -> Path:
    """The ``out`` a user gave (``default`` when None); an empty one is refused, not taken as '.'"""
    if out is None:
        return default
    if not str(out).strip():
        raise ConfigError("out", str(out), "a path (it is empty); leave the option out for "
                          f"the default, {default}")
    return Path(out)


#: Longest output folder name (bytes): room for the staging suffix within the usual 255.
MAX_FOLDER_NAME = 200


def _listed_outputs(record: Path) -> set[str] | None:
    """The file names ``record`` (a run's ``run.json``) lists as its outputs; None if unreadable."""
    try:
        outputs = read_json(record, max_bytes=MAX_RECORD_BYTES).get("outputs")
    except ConfigError:
        return None
    if not isinstance(outputs, list) or not all(isinstance(name, str) for name in outputs):
        return None
    return set(outputs)


#: The other folders wmrsim writes, by a file each holds and what that file says: a sweep's
#: (its manifest) and a rosbag2 export (the run record in its metadata's custom data).
FOREIGN_OUTPUTS = {"manifest.json": b'"chunks_total"', "metadata.yaml": b"wmrsim.run"}


def refuse_inside_outputs(target: str | Path) -> None:
    """Refuse an output path inside a folder another wmrsim command wrote (a run, an
    identification, ...): a file there that its record does not list would make the next
    command refuse to replace that folder."""
    target = Path(target)
    for parent in target.absolute().parents:
        for other in (RUN_RECORD, INVERSE_RECORD, COMPARE_RECORD, IDENTIFY_RECORD,
                      EXCITE_RECORD):
            if _is_record(parent / other):
                raise ConfigError("out", str(target), f"a path outside other wmrsim output "
                                  f"folders: {parent} is one ({other}), which a file inside "
                                  "would spoil")
        for other, mark in FOREIGN_OUTPUTS.items():  # a sweep's folder, an exported bag
            if has_mark(parent / other, mark, size=1_000_000):
                raise ConfigError("out", str(target), f"a path outside other wmrsim output "
                                  f"folders: {parent} is one ({other}), which a file inside "
                                  "would spoil")


def owned_target(path: str | Path, key: str, what: str, ours: Callable[[Path], bool],
                 suffixes: Sequence[str] = (), inside: str | Path | None = None) -> Path:
    """The one rule for a file a command writes at a path the user gives: ``path`` checked.

    It must be a new path, or a file this command wrote before (``ours(path)``
    recognises it by its content); never a folder, a device, a path under a
    file, or a path inside a folder another wmrsim command wrote (a run, an
    identification, ...) — except in ``inside``, the folder the command writes
    into by design (a run's own ``report.html``). ``suffixes`` (lower case, with
    the dot), when given, are the names it may end in. Anything else is a
    :class:`~wmrsim.errors.ConfigError` naming ``key``: nothing of the user's is
    ever replaced.
    """
    initial = what[:1]  # "an MCAP file", "an HTML report", "a Parquet file", "an empty ..."
    article = "an" if initial in "aeiouAEFHILMNORSX" and initial else "a"
    if not isinstance(path, str | os.PathLike) or not str(path).strip():
        raise ConfigError(key, str(path), f"{article} {what} path (it is empty)")
    target = Path(path)
    kind = path_kind(target, key, f"{article} {what} path")
    name = f"{article} {what} name" + (f" ending in {' or '.join(suffixes)}" if suffixes else "")
    if kind == "folder":
        raise ConfigError(key, str(path), f"{name}; this is a folder")
    if kind == "other":
        raise ConfigError(key, str(path), f"{name}; this is a device, a pipe or a socket "
                          "(write to a file, or use the shell's redirection)")
    if suffixes and target.suffix.lower() not in suffixes:
        raise ConfigError(key, str(path), f"a file name ending in {' or '.join(suffixes)} "
                          f"for the {what} (another file there could be someone else's)")
    if kind == "file" and not ours(target):
        raise ConfigError(key, str(path), f"a new file, or {article} {what} this command "
                          "wrote: this file is someone else's, which writing would replace")
    if inside is None or target.absolute().parent.resolve() != Path(inside).resolve():
        try:
            refuse_inside_outputs(target)
        except ConfigError as error:
            raise ConfigError(key, error.value, error.expected) from None
    return target


def check_output_folder(target: str | Path, owned: re.Pattern[str] = RUN_FILES,
                        record: str = RUN_RECORD) -> Path:
    """Refuse an output folder whose replacement would delete anything wmrsim did not write.

    ``target`` may be missing, empty, or a folder an earlier command of the
    same kind wrote: it holds its ``record`` (``run.json``; ``inverse.json``
    for ``wmrsim inverse``) and only plain files that match ``owned`` and
    that record lists as its outputs. Anything else (a file, a symbolic
    link, a folder with other files, one without a readable record, a name
    the system cannot take) is a :class:`~wmrsim.errors.ConfigError` naming
    ``out``, and nothing is touched.
    """
    target = Path(target)
    if len(target.name.encode("utf-8", "surrogateescape")) > MAX_FOLDER_NAME:
        raise ConfigError("out", str(target), f"a folder name of at most {MAX_FOLDER_NAME} bytes")
    try:
        if target.is_symlink():
            raise ConfigError("out", str(target), "a folder, not a symbolic link (give the "
                              f"folder it points to: {os.path.realpath(target)})")
        if target.exists() and not target.is_dir():
            raise ConfigError("out", str(target), "a folder for the outputs; this is a file")
        entries = list(target.iterdir()) if target.is_dir() else []
    except OSError as error:
        raise ConfigError("out", str(target), f"a folder path the system accepts "
                          f"({error.strerror})") from None
    refuse_inside_outputs(target)
    if not entries:
        return target
    listed = _listed_outputs(target / record)
    foreign = sorted(p.name for p in entries if listed is None or not (
        owned.match(p.name) and p.name in listed and p.is_file() and not p.is_symlink()))
    if foreign:
        shown = ", ".join(foreign[:3]) + (f" and {len(foreign) - 3} more"
                                          if len(foreign) > 3 else "")
        unlisted = "" if listed is not None else f" and no readable {record} listing them"
        raise ConfigError("out", str(target), f"a new folder, or one that wmrsim wrote: "
                          f"this one holds other things ({shown}){unlisted}, which replacing "
                          "it would delete")
    return target


@contextmanager
def staged_folder(target: str | Path, owned: re.Pattern[str] = RUN_FILES,
                  record: str = RUN_RECORD) -> Iterator[Path]:
    """Write an output folder beside ``target``, and swap it in only when the block completes.

    Yields the staging folder (``.NAME.staging-PID`` beside ``target``). When
    the block completes, the staging folder replaces ``target``, so the folder
    always holds exactly one run's files and never a mix of two; when it
    raises (a failed write, Ctrl-C), the staging folder is removed and
    ``target`` is untouched. What a killed run leaves behind is tidied by the
    next run into the same folder. ``target`` is checked first by
    :func:`check_output_folder`.
    """
    import shutil

    target = check_output_folder(target, owned, record).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    _tidy(target)
    staging = target.parent / f".{target.name}.staging-{os.getpid()}"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    try:
        yield staging
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    previous = target.parent / f".{target.name}.previous-{os.getpid()}"
    try:
        if target.exists():
            os.replace(target, previous)
        try:
            os.replace(staging, target)
        except OSError:
            if previous.exists():  # put the earlier folder back
                os.replace(previous, target)
            raise
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    shutil.rmtree(previous, ignore_errors=True)


# ---------------------------------------------------------------- records


def json_safe(value: Any) -> Any:
    """``value`` with every non-finite float (NaN, infinity) replaced by None: valid JSON."""
    if isinstance(value, float):
        return value if np.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(item) for item in value]
    return value


def write_json(path: str | Path, record: dict[str, Any]) -> Path:
    """Write a JSON object, indented, atomically; a non-finite number is written as null."""
    path = Path(path)
    text = json.dumps(json_safe(record), indent=2, allow_nan=False)
    with atomic_write(path) as stream:
        stream.write(text)
    return path


#: Largest run record read (bytes): records are kilobytes; this bounds a damaged one.
MAX_RECORD_BYTES = 50_000_000


def read_json(path: str | Path, what: str = "JSON file",
              max_bytes: int = MAX_RECORD_BYTES) -> dict[str, Any]:
    """Read a JSON object written by :func:`write_json`; anything else is an error naming it."""
    text = read_text(path, what, max_bytes)
    try:
        record = json.loads(text)
    except (ValueError, RecursionError) as error:  # bad JSON, a 5000-digit integer, deep nesting
        raise ConfigError("file", str(path), f"valid JSON ({what}): "
                          f"{quote(str(error))}") from None
    if not isinstance(record, dict):
        raise ConfigError("file", str(path), f"a JSON object ({what})")
    return record


@dataclass(frozen=True)
class RunRecord:
    """The record of a run, ``run.json`` in its folder.

    Attributes
    ----------
    scenario : dict
        The resolved scenario, in the scenario-file schema.
    method, frame, status, message : str
        Of the run (status ``"success"`` or ``"failed"``).
    warnings : list of str
    rows : int
        Stored rows of ``trajectory.csv``.
    wall_time_s : dict
        ``simulation`` and ``total`` wall time, s.
    summary : dict
        :func:`wmrsim.sim.summary.run_summary` of the run, with ``tracking``
        errors for a tracking run.
    outputs : list of str
        The files of the run folder, ``run.json`` included.
    wmrsim_version : str
    notes : list of str
        What was adjusted on the way (e.g. ``output_dt`` fitted to a new ``dt``).
    """

    scenario: dict[str, Any]
    method: str
    frame: str
    status: str
    message: str
    warnings: list[str]
    rows: int
    wall_time_s: dict[str, float]
    summary: dict[str, Any]
    outputs: list[str]
    wmrsim_version: str = ""
    notes: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return str(self.scenario.get("name", ""))

    def write(self, folder: str | Path) -> Path:
        """Write ``folder/run.json``."""
        data = asdict(self)
        data.update(data.pop("extra"))
        return write_json(Path(folder) / RUN_RECORD, data)

    def with_output(self, name: str) -> RunRecord:
        """The record with ``name`` added to its outputs (e.g. ``report.html``), before run.json."""
        if name in self.outputs:
            return self
        outputs = [item for item in self.outputs if item != RUN_RECORD]
        return replace(self, outputs=[*outputs, name, RUN_RECORD])

    @classmethod
    def read(cls, folder: str | Path) -> RunRecord:
        """Read ``folder/run.json``; a missing, damaged or foreign file is an error naming it."""
        path = Path(folder) / RUN_RECORD
        data = read_json(path, "a run record written by 'wmrsim run'")
        known = {f.name for f in fields(cls)} - {"extra"}
        kinds = {"scenario": dict, "summary": dict, "wall_time_s": dict, "outputs": list,
                 "warnings": list}
        for key, kind in kinds.items():
            if not isinstance(data.get(key), kind):
                raise ConfigError("file", f"{path}, key {key!r}",
                                  f"a run record written by 'wmrsim run' ({key} a {kind.__name__})")
        from wmrsim.io.scenario import build_robot, parse_scenario  # scenario imports this

        try:  # the same checks as a scenario file, so a damaged record cannot reach the numbers
            build_robot(parse_scenario(data["scenario"]))
        except ConfigError as error:
            raise error.under(f"{path}: scenario") from None
        values = {key: data[key] for key in known if key in data}
        for key, kind in (("method", str), ("frame", str), ("status", str), ("message", str),
                          ("wmrsim_version", str), ("rows", int), ("notes", list)):
            if not isinstance(values.get(key, kind()), kind):
                raise ConfigError("file", f"{path}, key {key!r}",
                                  f"a run record written by 'wmrsim run' ({key} a {kind.__name__})")
            values.setdefault(key, kind())
        return cls(**values, extra={k: v for k, v in data.items() if k not in known})
