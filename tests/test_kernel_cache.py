"""The kernels' disk cache never outlives an edit of the physics compiled into it.

numba checks only the timestamp of the file that defines a kernel; the
equations and inputs it inlines live elsewhere. These tests edit a private
copy of the package, as a developer with an editable install would, and show
that the compiled path then runs the edited physics, not the cached old one.
"""

from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import wmrsim
from wmrsim.sim import kernels

PACKAGE = Path(wmrsim.__file__).resolve().parent

#: Runs one robot on both paths and prints the final velocities as JSON.
SCRIPT = """
import json
import wmrsim
robot = wmrsim.Robot(mass=12.0, inertia=0.35, com=(0.08, -0.05), viscous=(0.4, 0.9, 0.15))
ends = {engine: wmrsim.simulate(robot, [0, 0, 0.5], [0.4, -0.3, 1.1], [1.0, -0.4, 0.3],
                                duration=1.0, dt=0.01, method="rk4", engine=engine).zeta[-1]
        for engine in ("compiled", "python")}
print(json.dumps({"package": wmrsim.__file__, **{k: v.tolist() for k, v in ends.items()}}))
"""

#: An edit of the physics appended to the copy's equations module: no Coriolis terms.
EDIT = '''

@jitable
def coriolis(m, x_bc, y_bc, u, v, r):
    """The test's edit: the Coriolis and centripetal vector switched off."""
    zero = 0.0 * m
    return (zero, zero, zero)
'''


def run_copy(root: Path, cache: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "NUMBA_CACHE_DIR": str(cache)}
    done = subprocess.run([sys.executable, "-c", SCRIPT], env=env, capture_output=True,
                          text=True, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_an_edit_of_the_equations_drops_the_stale_compiled_kernels(tmp_path):
    copy = tmp_path / "src" / "wmrsim"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    cache = tmp_path / "numba-cache"

    before = run_copy(tmp_path, cache)
    assert Path(before["package"]).resolve().is_relative_to(copy)  # the copy, not the install
    np.testing.assert_allclose(before["compiled"], before["python"], rtol=1e-12, atol=1e-14)
    cached = sorted(cache.rglob("kernels.*.nb[ic]"))
    stamps = list(cache.rglob(kernels.FINGERPRINT_FILE))
    assert cached and len(stamps) == 1
    old_stamp = stamps[0].read_text()

    equations = copy.joinpath(*kernels.INLINED_MODULES[0].split(".")[1:]).with_suffix(".py")
    equations.write_text(equations.read_text() + EDIT)
    after = run_copy(tmp_path, cache)

    # the edit matters, and the compiled path runs it rather than the cached old physics
    assert np.abs(np.subtract(after["python"], before["python"])).max() > 1e-3
    np.testing.assert_allclose(after["compiled"], after["python"], rtol=1e-12, atol=1e-14)
    assert stamps[0].read_text() != old_stamp


#: The files of compiled kernels: numba caches each on its own (every ``@njit(cache=...)``).
KERNEL_FILES = sorted(path for path in (PACKAGE / "sim").glob("*.py")
                      if "@njit(cache=" in path.read_text())


def test_the_kernels_live_in_the_files_the_fingerprint_names():
    names = {f"wmrsim.sim.{path.stem}" for path in KERNEL_FILES}
    assert "wmrsim.sim.kernels" in names and len(names) > 1
    assert names - {"wmrsim.sim.kernels"} <= set(kernels.INLINED_MODULES)  # gym.kernel's too


@pytest.mark.parametrize("path", KERNEL_FILES, ids=lambda path: path.stem)
def test_the_fingerprint_covers_every_module_the_kernels_import_from(path):
    tree = ast.parse(path.read_text())
    typing_only = {id(node) for block in ast.walk(tree) if isinstance(block, ast.If)
                   and ast.unparse(block.test) == "TYPE_CHECKING" for node in ast.walk(block)}
    imported = {node.module for node in ast.walk(tree)
                if isinstance(node, ast.ImportFrom) and node.module
                and node.module.startswith("wmrsim") and id(node) not in typing_only}
    imported.discard("wmrsim._jit")  # the registry of jitable functions, no physics
    imported.discard("wmrsim.errors")  # the warning class of the vector-width choice
    assert imported <= set(kernels.INLINED_MODULES), imported - set(kernels.INLINED_MODULES)
    last = tree.body[-1]  # the guard runs last, before any of the file's kernels is loaded
    assert isinstance(last, ast.Expr) and ast.unparse(last).startswith("drop_stale_cache(")


@pytest.mark.parametrize("path", KERNEL_FILES, ids=lambda path: path.stem)
def test_the_guard_reads_a_real_cache_folder_and_stamps_it(path):
    folder = kernels.cache_folder()
    assert folder is not None and folder.is_dir()
    stamp = folder / f"wmrsim-{path.stem}.fingerprint"
    assert stamp.read_text() == kernels.source_fingerprint(path)
    assert (folder / kernels.FINGERPRINT_FILE).is_file()


#: Before the script: every one of numba's cache locators finds its folder read-only, as with
#: a read-only site-packages and home (root writes through chmod, so it is simulated here).
READ_ONLY = """
import errno
from numba.core import caching

def read_only(self):
    raise OSError(errno.EROFS, "Read-only file system", self.get_cache_path())

caching._CacheLocator.ensure_cache_path = read_only
"""
#: Only NUMBA_CACHE_DIR's locator, at a path no one can create (below a file).
UNWRITABLE_DIR = {"NUMBA_CACHE_DIR": "/dev/null/numba-cache",
                  "NUMBA_CACHE_LOCATOR_CLASSES": "UserProvidedCacheLocator"}


@pytest.mark.slow
@pytest.mark.parametrize("how", ["read-only locators", "unwritable NUMBA_CACHE_DIR"])
def test_without_a_writable_cache_folder_the_kernels_run_uncached_with_one_note(how):
    env = {key: value for key, value in os.environ.items() if not key.startswith("NUMBA_CACHE")}
    script = SCRIPT
    if how == "read-only locators":
        script = READ_ONLY + SCRIPT
    else:
        from numba.core import config

        if not hasattr(config, "CACHE_LOCATOR_CLASSES"):
            pytest.skip("numba before 0.68 has no NUMBA_CACHE_LOCATOR_CLASSES")
        env.update(UNWRITABLE_DIR)
    done = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    notes = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(notes) == 1 and "WmrsimWarning" in notes[0], notes
    assert kernels.NO_CACHE_NOTE in notes[0]
    ends = json.loads(done.stdout.strip().splitlines()[-1])
    np.testing.assert_allclose(ends["compiled"], ends["python"], rtol=1e-12, atol=1e-14)


def test_numbas_own_cache_folder_is_used_when_one_is_writable():
    assert kernels.CACHE is True  # this checkout can be written: the standard behaviour
    folder = kernels.cache_folder()
    assert folder is not None and os.access(folder, os.W_OK)


@pytest.mark.slow
def test_the_command_line_says_in_one_note_that_the_kernels_were_not_cached(tmp_path):
    from numba.core import config

    from wmrsim import cli

    assert kernels.NO_CACHE_NOTE.startswith(cli.NO_CACHE_START)
    if not hasattr(config, "CACHE_LOCATOR_CLASSES"):
        pytest.skip("numba before 0.68 has no NUMBA_CACHE_LOCATOR_CLASSES")
    env = {key: value for key, value in os.environ.items() if not key.startswith("NUMBA_CACHE")}
    env.update(UNWRITABLE_DIR)
    done = subprocess.run([sys.executable, "-m", "wmrsim", "run", "circle", "--method", "rk4",
                           "--dt", "0.001", "--out", str(tmp_path / "run"), "-q",
                           "--no-animation", "--no-figures"], env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("note: numba finds no writable"), lines
    record = json.loads((tmp_path / "run" / "run.json").read_text())
    assert "(compiled)" in record["message"] and kernels.NO_CACHE_NOTE in record["notes"]
