"""The package layout: imports flow one way, no private name crosses a module, old paths warn."""

from __future__ import annotations

import ast
import importlib
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

import wmrsim
from wmrsim import _compat

PACKAGE = Path(wmrsim.__file__).resolve().parent

#: The layers, bottom to top; a module may import from its own layer and those below.
LAYERS = ("base", "physics", "sim", "control", "io", "viz", "studies", "teach", "gym", "commands",
          "cli", "api")
#: Modules outside the layer subpackages.
TOP_LEVEL = {"wmrsim.errors": "base", "wmrsim.validation": "base", "wmrsim._jit": "base",
             "wmrsim._version": "base", "wmrsim.cli": "cli", "wmrsim.__main__": "cli",
             "wmrsim": "api", "wmrsim._compat": "api", "wmrsim.urdf": "api",
             "wmrsim.symbolic": "api"}
#: Convenience methods of lower layers that hand their work to the file formats, imported
#: inside the method (as pandas' DataFrame.to_csv does): the one way down-to-up, by name.
CONVENIENCES = {
    ("wmrsim.sim.trajectory", "wmrsim.io.formats"): "Trajectory.to_csv, save and load",
    ("wmrsim.sim.trajectory", "wmrsim.io.ros"): "Trajectory.to_mcap",
    ("wmrsim.sim.trajectory", "wmrsim.viz.notebook"): "Trajectory._repr_html_",
    ("wmrsim.sim.inputs", "wmrsim.io.formats"): "TableWrench.from_csv",
    ("wmrsim.control.inverse", "wmrsim.io.formats"): "RequiredWrench.to_csv",
}


def module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    if module in TOP_LEVEL:
        return TOP_LEVEL[module]
    sub = module.split(".")[1]
    assert sub in LAYERS, f"{module} is in no layer; add its subpackage to LAYERS"
    return sub


def is_module(name: str) -> bool:
    return (PACKAGE.parent / Path(*name.split("."))).with_suffix(".py").is_file() or \
        (PACKAGE.parent / Path(*name.split(".")) / "__init__.py").is_file()


def imports(path: Path) -> list[tuple[str, str, bool]]:
    """(imported module, imported name, inside a function) of every wmrsim import in a file."""
    tree = ast.parse(path.read_text())
    nested = {id(node) for fn in ast.walk(tree)
              if isinstance(fn, ast.FunctionDef | ast.AsyncFunctionDef) for node in ast.walk(fn)}
    typing_only = {id(node) for block in ast.walk(tree)
                   if isinstance(block, ast.If) and "TYPE_CHECKING" in ast.unparse(block.test)
                   for node in ast.walk(block)}
    found = []
    for node in ast.walk(tree):
        if id(node) in typing_only:  # never executed: annotations only
            continue
        if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "wmrsim":
            for alias in node.names:
                target = f"{node.module}.{alias.name}"
                module = target if is_module(target) else node.module
                found.append((module, alias.name, id(node) in nested))
        elif isinstance(node, ast.Import):
            found += [(alias.name, "", id(node) in nested) for alias in node.names
                      if alias.name.split(".")[0] == "wmrsim"]
    return found


SOURCES = sorted(PACKAGE.rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: module_name(p))
def test_no_module_imports_from_a_layer_above_it(path):
    source = module_name(path)
    if layer(source) == "api":
        return  # the public facade re-exports every layer
    for target, _, inside_function in imports(path):
        if target == "wmrsim":
            target = "wmrsim" if not inside_function else target
        above = LAYERS.index(layer(target)) > LAYERS.index(layer(source))
        if above and (source, target) in CONVENIENCES:
            assert inside_function, f"{source} imports {target} at module level"
            continue
        assert not above, f"{source} ({layer(source)}) imports {target} ({layer(target)})"


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: module_name(p))
def test_no_private_name_crosses_a_module_boundary(path):
    for target, name, _ in imports(path):
        private = name.startswith("_") and not name.startswith("__")
        assert not private or is_module(f"{target}") and target.endswith(name), \
            f"{module_name(path)} imports the private name {name} from {target}"


def test_every_subpackage_is_a_layer_and_the_conveniences_exist():
    subpackages = {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()}
    assert subpackages <= set(LAYERS)
    for (source, target), what in CONVENIENCES.items():
        path = PACKAGE.parent.joinpath(*source.split(".")).with_suffix(".py")
        assert any(t == target and inside for t, _, inside in imports(path)), what


def test_the_public_api_is_complete_and_every_name_resolves():
    for name in wmrsim.__all__:
        assert getattr(wmrsim, name) is not None, name
    for name in ("WheelLayout", "differential", "mecanum_4", "omni_3", "skid_steer_4", "preset",
                 "simulate_differential", "Reference", "FigureEight", "computed_torque",
                 "PosePath", "simulate_kinematics", "RigidBody", "SimulationOptions"):
        assert name in wmrsim.__all__, name
    assert wmrsim.simulate_kinematics.__annotations__["return"] in ("PosePath", wmrsim.PosePath)


def test_importing_wmrsim_loads_no_heavy_library():
    code = ("import sys, wmrsim, wmrsim.cli; "
            "print(sorted(m for m in ('scipy', 'matplotlib', 'numba', 'pydantic', 'yaml') "
            "if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip() == "[]", done.stdout


@pytest.mark.parametrize("old", sorted(_compat.MOVED))
def test_old_module_paths_still_work_and_warn(old):
    stand_in = importlib.import_module(f"wmrsim.{old}")
    public = [name for module in _compat.MOVED[old]
              for name in getattr(importlib.import_module(module), "__all__", None)
              or [n for n in vars(importlib.import_module(module)) if not n.startswith("_")]]
    name = public[0]
    with pytest.warns(DeprecationWarning, match=f"wmrsim.{old}.{name} moved to"):
        value = getattr(stand_in, name)
    assert value is getattr(importlib.import_module(_compat.MOVED[old][0]), name, value)


def test_renamed_names_keep_their_old_spelling_with_a_warning():
    with pytest.warns(DeprecationWarning, match="check_differential_layout"):
        from wmrsim.differential import check_layout
    from wmrsim.physics.differential import check_differential_layout

    assert check_layout is check_differential_layout
    with pytest.warns(DeprecationWarning, match="wmrsim.sim.stepping.TimeGrid"):
        from wmrsim.simulate import TimeGrid  # noqa: F401
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert callable(wmrsim.simulate)  # the function, not the old module
