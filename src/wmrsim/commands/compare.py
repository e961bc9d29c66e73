"""``wmrsim compare``: overlay runs and find their largest differences from the first.

Writes ``compare.png`` (the runs overlaid) and ``compare.json`` (the largest
difference of each channel, and the list of outputs), replacing the folder as
a whole as ``wmrsim run`` does (:func:`~wmrsim.io.formats.staged_folder`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from wmrsim.errors import OutputError
from wmrsim.io.formats import (
    COMPARE_FILES,
    COMPARE_RECORD,
    check_output_folder,
    load_run,
    output_path,
    staged_folder,
    write_json,
)
from wmrsim.sim.summary import Comparison, compare
from wmrsim.sim.trajectory import Trajectory


@dataclass(frozen=True, eq=False)
class CompareOutcome:
    """The runs, their :class:`~wmrsim.sim.summary.Comparison` and what was written."""

    runs: list[Trajectory]
    result: Comparison
    folder: Path
    record: dict[str, Any]


#: Where ``wmrsim compare`` writes by default.
COMPARE_FOLDER = "wmrsim-out/compare"


def compare_runs(sources: Sequence[str | Path], *, out: str | Path = COMPARE_FOLDER
                 ) -> CompareOutcome:
    """Compare run folders (or trajectory files) with the first one.

    Raises
    ------
    ConfigError
        When a run cannot be read or the runs do not overlap in time.
    OutputError
        When the outputs cannot be written.
    """
    folder = output_path(out, Path(COMPARE_FOLDER))
    check_output_folder(folder, COMPARE_FILES, COMPARE_RECORD)
    runs = [load_run(source) for source in sources]
    result = compare(runs)
    record: dict[str, Any] = {
        "reference": result.names[0], "runs": list(result.names[1:]),
        "channels": list(result.channels), "max_difference": result.max_difference.tolist(),
        "t": [float(result.t[0]), float(result.t[-1])]}
    from wmrsim.commands.run import drawn
    from wmrsim.viz.plots import plot_comparison, save_figure

    try:
        with staged_folder(folder, COMPARE_FILES, COMPARE_RECORD) as staging:
            picture = staging / "compare.png"
            name, note = drawn(picture, lambda: save_figure(plot_comparison(runs), picture).name)
            record["outputs"] = [*([name] if name else []), COMPARE_RECORD]
            record["notes"] = [note] if note else []
            write_json(staging / COMPARE_RECORD, record)
    except OSError as error:
        raise OutputError(folder, error) from None
    return CompareOutcome(runs, result, folder, record)
