"""The course companion's costs: symbolic derivations, notebooks, inline animations, report.

    python benchmarks/bench_course.py [--repeats 3]

- ``wmrsim.symbolic.derive`` per method and extension (s, median of the repeats,
  SymPy's caches cleared before each so every call derives from scratch);
- each notebook executed top to bottom with nbclient, in full and in the
  small-parameter mode the tests use (s, one run each: a kernel per run);
- ``wmrsim.animate`` of the lecture's circle run as shown in a notebook, the
  HTML5 video and the JavaScript player (s and MB of HTML);
- ``wmrsim report`` of the figure-eight run (s and MB of page).

Writes benchmarks/results/course.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

import wmrsim

ROOT = Path(__file__).resolve().parent.parent
CASES = {
    "body": {},
    "point mass + viscous": {"point_masses": 1, "viscous": True},
    "differential wheels": {"wheels": "differential"},
    "all three": {"point_masses": 1, "viscous": True, "wheels": "differential"},
}


def derive_seconds(repeats: int) -> dict[str, dict[str, float]]:
    import sympy

    from wmrsim.symbolic import derive

    out: dict[str, dict[str, float]] = {}
    for method in ("newton-euler", "lagrange"):
        for case, options in CASES.items():
            samples = []
            for _ in range(repeats):
                sympy.core.cache.clear_cache()
                start = time.perf_counter()
                derive(method, "inertial", **options)
                samples.append(time.perf_counter() - start)
            out.setdefault(method, {})[case] = statistics.median(samples)
    return out


def notebook_seconds() -> dict[str, dict[str, float]]:
    import nbclient
    import nbformat

    out: dict[str, dict[str, float]] = {}
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        for mode, quick in (("full", ""), ("quick", "1")):
            os.environ["WMRSIM_NOTEBOOK_QUICK"] = quick
            notebook = nbformat.read(path, as_version=4)
            with tempfile.TemporaryDirectory() as folder:
                start = time.perf_counter()
                nbclient.NotebookClient(notebook, timeout=600, kernel_name="python3",
                                        resources={"metadata": {"path": folder}}).execute()
                out.setdefault(path.stem, {})[mode] = time.perf_counter() - start
    os.environ.pop("WMRSIM_NOTEBOOK_QUICK", None)
    return out


def animation_costs() -> dict[str, dict[str, float]]:
    run = wmrsim.simulate_scenario("circle")
    out = {}
    for display in ("video", "jshtml"):
        animation = wmrsim.animate(run, display=display)
        start = time.perf_counter()
        html = animation._repr_html_()
        out[display] = {"seconds": time.perf_counter() - start, "frames": animation.frame_count,
                        "megabytes": len(html) / 1e6}
    return out


def report_costs() -> dict[str, float]:
    from wmrsim.commands.run import OutputOptions, run_scenario
    from wmrsim.viz.report import write_report

    with tempfile.TemporaryDirectory() as folder:
        run_scenario(ROOT / "examples" / "figure-eight-tracking.yaml", out=Path(folder) / "run",
                     outputs=OutputOptions(figure_format=None, animation=None))
        start = time.perf_counter()
        page = write_report(Path(folder) / "run")
        seconds = time.perf_counter() - start
        return {"seconds": seconds, "megabytes": page.stat().st_size / 1e6}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    results = {"derive_s": derive_seconds(args.repeats), "notebooks_s": notebook_seconds(),
               "animation": animation_costs(), "report": report_costs()}
    folder = ROOT / "benchmarks" / "results"
    folder.mkdir(exist_ok=True)
    (folder / "course.json").write_text(json.dumps(results, indent=2) + "\n")
    print("derive (inertial frame), s:")
    for method, cases in results["derive_s"].items():
        print(f"  {method:13s} " + "  ".join(f"{case}: {s:.2f}" for case, s in cases.items()))
    print("notebooks, s (full / quick):")
    for name, modes in results["notebooks_s"].items():
        print(f"  {name:38s} {modes['full']:6.1f} / {modes['quick']:5.1f}")
    for display, cost in results["animation"].items():
        print(f"animate, {display}: {cost['frames']} frames in {cost['seconds']:.2f} s, "
              f"{cost['megabytes']:.2f} MB")
    report = results["report"]
    print(f"report: {report['seconds']:.2f} s, {report['megabytes']:.2f} MB")


if __name__ == "__main__":
    main()
