"""Command-line latency: how long each command takes, against importing NumPy and SciPy.

Run with ``make bench`` (or ``python benchmarks/bench_cli.py``). Each command
runs as a fresh process, as a user types it, warm (bytecode compiled, page
cache hot); the figure is the median of repeats, and each is also given as a
ratio to ``python -c "import numpy, scipy.integrate"`` measured in the same
run, which cancels most of the machine's speed. The floor is a one-command
typer app that imports what every wmrsim command needs (NumPy, pydantic,
PyYAML, typer, rich): no wmrsim command can start faster. Prints a table and
writes ``benchmarks/results/cli.json``. Timings are reported, never asserted.
"""

from __future__ import annotations

import compileall
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import wmrsim

RESULTS = Path(__file__).with_name("results")
#: The issue's targets, as ratios to the baseline.
TARGETS = {"wmrsim --help": 0.6, "wmrsim check FILE": 0.6,
           "wmrsim run --no-figures --no-animation": 0.8, "wmrsim run --no-animation": 2.2}
FLOOR_APP = '''
import typer
app = typer.Typer(add_completion=False)
@app.command()
def check(scenario: str) -> None:
    import numpy, pydantic, yaml
    from rich.console import Console
    Console().print("ok")
@app.command()
def other() -> None:
    pass
app()
'''


def median_wall(command: list[str], env: dict[str, str], cwd: Path, repeats: int) -> float:
    """Median wall time (s) of running ``command`` as a new process, after one warm-up run."""
    subprocess.run(command, env=env, cwd=cwd, capture_output=True, check=True)
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, env=env, cwd=cwd, capture_output=True, check=True)
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main(repeats: int = 9) -> None:
    # as on a user's machine: bytecode written and read (some sandboxes switch it off)
    env = {key: value for key, value in os.environ.items() if key != "PYTHONDONTWRITEBYTECODE"}
    compileall.compile_dir(Path(wmrsim.__file__).parent, quiet=1)
    script = Path(sys.executable).with_name("wmrsim")
    wmrsim_command = [str(script)] if script.is_file() else [sys.executable, "-m", "wmrsim"]
    with tempfile.TemporaryDirectory() as folder:
        here = Path(folder)
        scenario = here / "circle.yaml"
        scenario.write_text(subprocess.run([*wmrsim_command, "scenarios", "--export", "circle"],
                                           capture_output=True, text=True, check=True).stdout)
        (here / "floor.py").write_text(FLOOR_APP)
        commands = {
            "baseline: python -c 'import numpy, scipy.integrate'":
                [sys.executable, "-c", "import numpy, scipy.integrate"],
            "floor: typer app importing numpy, pydantic, yaml, rich":
                [sys.executable, "floor.py", "check", "circle.yaml"],
            "wmrsim --help": [*wmrsim_command, "--help"],
            "wmrsim check FILE": [*wmrsim_command, "check", "circle.yaml"],
            "wmrsim run --no-figures --no-animation":
                [*wmrsim_command, "run", "-q", "--no-figures", "--no-animation", "-o", "a"],
            "wmrsim run --no-animation":
                [*wmrsim_command, "run", "-q", "--no-animation", "-o", "b"],
            "wmrsim run": [*wmrsim_command, "run", "-q", "-o", "c"],
        }
        seconds = {label: median_wall(command, env, here, repeats)
                   for label, command in commands.items()}
    base = next(iter(seconds.values()))
    results = {
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "processor": platform.processor() or platform.machine(),
                    "cpus": os.cpu_count(), "wmrsim": wmrsim.__version__},
        "repeats": repeats,
        "seconds": seconds,
        "ratio_to_baseline": {label: value / base for label, value in seconds.items()},
        "targets": TARGETS,
    }
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / "cli.json").write_text(json.dumps(results, indent=2))
    print(f"{'command':<58} {'s':>7} {'ratio':>7} {'target':>7}")
    for label, value in seconds.items():
        target = TARGETS.get(label)
        print(f"{label:<58} {value:7.3f} {value / base:7.2f} "
              f"{'' if target is None else f'<= {target}':>7}")
    print(f"written to {RESULTS / 'cli.json'}")


if __name__ == "__main__":
    main()
