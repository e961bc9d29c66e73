"""``wmrsim sweep``: run a sweep file into a folder, then its summary, indices and plots."""

from __future__ import annotations

import shlex
import time
import warnings
from dataclasses import dataclass
from pathlib import Path

from wmrsim.errors import WmrsimWarning

#: The exit code of a sweep stopped because its Dask cluster is gone (``--resume`` goes on).
EXIT_INTERRUPTED = 4


@dataclass(frozen=True)
class SweepOutcome:
    """What ``wmrsim sweep`` prints: the folder, the files, the status counts, the notes and
    (when the analysis refused) why the sensitivity tables are missing."""

    folder: Path
    samples: int
    status: dict[str, int]
    files: tuple[str, ...]
    wall_time: float
    notes: tuple[str, ...] = ()
    refused: str | None = None


def sweep_study(spec: str | Path, out: str | Path, *, scheduler: str = "local",
                workers: int | None = None, resume: bool = False, on_failure: str = "refuse",
                plots: bool = True, progress: bool = False) -> SweepOutcome:
    """Run ``spec`` into ``out`` (:func:`wmrsim.studies.run.sweep`), then write
    ``summary.csv``, the sensitivity tables of a saltelli or morris design and the plots
    (:mod:`wmrsim.studies.report`). Raises :class:`~wmrsim.errors.ConfigError` for bad input;
    failed samples that stop the analysis are in the outcome's ``refused``."""
    import json

    from wmrsim.errors import ConfigError
    from wmrsim.studies import report
    from wmrsim.studies.designs import SENSITIVITY_DESIGNS
    from wmrsim.studies.run import MANIFEST, sweep
    from wmrsim.studies.sensitivity import ON_FAILURE, FailedSamples
    from wmrsim.studies.spec import load_sweep

    if on_failure not in ON_FAILURE:
        raise ConfigError("--on-failure", on_failure, "refuse or drop")
    clock = time.perf_counter()
    study = load_sweep(spec)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", WmrsimWarning)
        sweep(study, out, scheduler=scheduler, workers=workers, resume=resume,
              return_table=False, progress=progress)
    notes = [str(w.message) for w in caught if issubclass(w.category, WmrsimWarning)]
    folder = Path(out)
    manifest = json.loads((folder / MANIFEST).read_text(encoding="utf-8"))
    files = [MANIFEST, "results/", str(report.write_summary(folder, study).name)]
    refused, indices = None, {}
    if study.spec.design.type in SENSITIVITY_DESIGNS:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always", WmrsimWarning)
                written, indices = report.sensitivity_tables(folder, study, on_failure)
            notes += [str(w.message) for w in caught if issubclass(w.category, WmrsimWarning)]
            files += [path.name for path in written.values()]
        except FailedSamples as error:
            refused = str(error)
    if plots:
        files += [f"plots/{path.name}" for path in report.write_plots(folder, study, indices)]
    return SweepOutcome(folder, study.samples, manifest["status"], tuple(files),
                        time.perf_counter() - clock, tuple(dict.fromkeys(notes)), refused)


def resume_command(spec: str | Path, out: str | Path, *, scheduler: str = "local",
                   workers: int | None = None, on_failure: str = "refuse", plots: bool = True,
                   progress: bool = True) -> str:
    """The ``wmrsim sweep ... --resume`` command line that goes on with an interrupted sweep
    run with these options, quoted for a POSIX shell."""
    words = ["wmrsim", "sweep", str(spec), "--out", str(out)]
    if scheduler != "local":
        words += ["--scheduler", scheduler]
    if workers is not None:
        words += ["--workers", str(workers)]
    if on_failure != "refuse":
        words += ["--on-failure", on_failure]
    words += [*([] if plots else ["--no-plots"]), *([] if progress else ["--quiet"]),
              "--resume"]
    return shlex.join(words)
