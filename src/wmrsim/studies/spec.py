"""Sweep files: a base scenario, a design, and the scenario keys the design varies.

The schema (YAML or JSON, unknown keys refused with their path)::

    base: circle                  # a built-in scenario or a scenario file (relative to this file)
    design: {type: sobol, samples: 4096, seed: 7}     # grid | random | lhs | sobol
    parameters:                   # scenario key paths, with list indices
      robot.mass: {uniform: [5.0, 15.0]}              # kg
      robot.com[0]: {uniform: [-0.1, 0.1]}            # m
      friction.viscous: {normal: [0.5, 0.05]}         # N s/m
    metrics: [final.u, final.r, max.r, energy.input]  # wmrsim.studies.metrics.METRICS
    chunk: 20000                  # samples per task

A ``grid`` design takes ``values: [...]`` or ``linspace: [start, stop, count]``
for each parameter (its samples are their Cartesian product: ``samples`` may
be left out); the others take a distribution (:data:`~wmrsim.studies.designs.DISTRIBUTIONS`)
and ``samples`` (a power of two for ``sobol``). A key path names a number of
the base scenario, defaults included (``robot.com[0]`` exists even where the
base leaves ``com`` out); :func:`load_sweep` refuses one that does not, and a
range that reaches values the scenario refuses (``robot.mass`` from -1 kg),
trying the scenario at each parameter's finite bounds (a grid's smallest and
largest level, a uniform's or truncated normal's bounds; an unbounded
distribution at its centre: samples it draws beyond what the scenario takes
are the study's refused samples). :meth:`Sweep.scenario` is the scenario of
one row of the design.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import warnings
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, StrictInt, ValidationError

from wmrsim.errors import ConfigError, ConfigErrors, Text, WmrsimWarning
from wmrsim.io.formats import existing_file, read_document
from wmrsim.io.scenario import Scenario, build_run, config_errors, parse_scenario
from wmrsim.studies.designs import (
    DESIGNS,
    DISTRIBUTIONS,
    Distribution,
    Levels,
    design_points,
    table_rows,
)
from wmrsim.studies.execute import probe_metrics
from wmrsim.studies.metrics import check_metrics

#: What an unknown key of a sweep file is told.
SWEEP_KEYS = ("no such key here (a sweep file has base, design {type, samples, seed, "
              "second_order, levels}, parameters, metrics and chunk)")
#: The most parameters a sweep varies (each is tried on the scenario when the file loads).
MAX_PARAMETERS = 256
#: The most samples per task.
MAX_CHUNK = 10**7
#: One segment of a key path: a name, then any number of ``[index]``.
_SEGMENT = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)")


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class DesignSpec(_Spec):
    """``design:``: the type, the number of samples (none for a grid) and the seed."""

    type: Literal["grid", "random", "lhs", "sobol", "saltelli", "morris"]
    samples: Annotated[StrictInt, Field(ge=1, le=2**50)] | None = None
    seed: Annotated[StrictInt, Field(ge=0)] = 0
    second_order: StrictBool = False
    levels: Annotated[StrictInt, Field(ge=2, le=1000)] = 4


class SweepSpec(_Spec):
    """A sweep file as validated data (see the module's docstring)."""

    base: str
    design: DesignSpec
    parameters: dict[str, dict[str, Any]]
    metrics: list[Any] | None = None
    chunk: Annotated[StrictInt, Field(ge=1, le=MAX_CHUNK)] = 20000


def key_path(text: Any) -> tuple[str | int, ...]:
    """``"robot.com[0]"`` as ``("robot", "com", 0)``; else an error naming the text."""
    if not isinstance(text, str) or not text:
        raise ConfigError("parameters", text, "a scenario key path such as robot.mass or "
                          "robot.com[0]")
    segments: list[str | int] = []
    for part in text.split("."):
        match = _SEGMENT.fullmatch(part)
        if match is None:
            raise ConfigError(f"parameters.{text}", Text("a key path"), "names joined by '.', "
                              "each followed by any list indices [0], [1], ... (e.g. "
                              "robot.com[0], input.wrench[2])")
        segments.append(match.group(1))
        segments += [int(index) for index in re.findall(r"\d+", match.group(2))]
    return tuple(segments)


def _show(segments: tuple[str | int, ...]) -> str:
    return "".join(f"[{s}]" if isinstance(s, int) else (f".{s}" if i else s)
                   for i, s in enumerate(segments))


def set_key(raw: dict[str, Any], defaults: dict[str, Any], segments: tuple[str | int, ...],
            value: float) -> dict[str, Any]:
    """A copy of the scenario mapping ``raw`` with the number at ``segments`` set to ``value``.

    A key the mapping leaves out is taken from ``defaults`` (the validated
    scenario's values) on the way; a path that leads nowhere, past a list's
    end, or to something that is not a number is an error naming it.
    """
    data = copy.deepcopy(raw)
    node, default, where = data, defaults, f"parameters.{_show(segments)}"
    for depth, segment in enumerate(segments):
        here, above = _show(segments[:depth + 1]), _show(segments[:depth]) or "the scenario"
        if isinstance(segment, str):
            if not isinstance(node, dict):
                raise ConfigError(where, Text(f"{above} holding no keys"),
                                  "a key path into the scenario's mappings")
            known = default if isinstance(default, dict) else {}
            if segment not in node:
                if segment not in known:
                    keys = ", ".join(sorted(known)) or "none here"
                    raise ConfigError(where, Text(f"no key {here} in the scenario"),
                                      f"a key of the scenario ({keys})")
                node[segment] = copy.deepcopy(known[segment])
            child, default = node[segment], known.get(segment)
        else:
            if not isinstance(node, list):
                raise ConfigError(where, Text(f"{above} holding no list"),
                                  "an index into a list of the scenario")
            if segment >= len(node):
                raise ConfigError(where, Text(f"index {segment} of a list of {len(node)}"),
                                  f"an index from 0 to {len(node) - 1}")
            child = node[segment]
            default = default[segment] if isinstance(default, list) and segment < len(
                default) else None
        if depth < len(segments) - 1:
            node = child
        elif isinstance(child, dict | list | bool) or child is None:
            raise ConfigError(where, Text(f"{here} holding {type(child).__name__}"),
                              "a key path to one number of the scenario (index into a list, "
                              "e.g. robot.com[0])")
        else:
            node[segment] = value
    return data


def _named_files(node: Any) -> list[str]:
    """The ``file:`` values anywhere in a scenario mapping (the files it reads)."""
    if isinstance(node, dict):
        return [v for k, v in node.items() if k == "file" and isinstance(v, str)] + [
            name for v in node.values() for name in _named_files(v)]
    if isinstance(node, list):
        return [name for v in node for name in _named_files(v)]
    return []


def _parameter(path: str, spec: Any, grid: bool) -> Distribution | Levels:
    """A parameter's levels (grid) or distribution (the other designs)."""
    where = f"parameters.{path}"
    if not isinstance(spec, dict) or len(spec) != 1:
        kinds = "values or linspace" if grid else ", ".join(DISTRIBUTIONS)
        raise ConfigError(where, spec, f"one key: {kinds}")
    (kind, args), = spec.items()
    if grid:
        if kind == "values":
            return Levels.listed(args, where)
        if kind == "linspace":
            return Levels.linspace(args, where)
        raise ConfigError(f"{where}.{kind}", args, "values: [...] or linspace: [start, stop, "
                          "count] for a grid design (distributions are for the other designs)")
    if kind in ("values", "linspace"):
        raise ConfigError(f"{where}.{kind}", args, f"a distribution ({', '.join(DISTRIBUTIONS)}) "
                          "for a design other than grid (values and linspace are a grid's)")
    return Distribution(kind, tuple(args) if isinstance(args, list) else args, where)


def _probes(parameter: Distribution | Levels) -> tuple[float, ...]:
    """The values at which a parameter's range is tried on the scenario."""
    if isinstance(parameter, Levels):
        return (min(parameter.values), max(parameter.values))
    if parameter.kind in ("uniform", "truncnormal"):
        return parameter.support()
    centre = parameter.args[0]  # (a lognormal's median: its checks keep exp finite)
    return (math.exp(centre),) if parameter.kind == "lognormal" else (centre,)


@dataclass(frozen=True, eq=False)
class Sweep:
    """A validated sweep: the base scenario (as written and as validated), the key paths, the
    parameters' levels or distributions, the design and its size."""

    spec: SweepSpec
    raw: dict[str, Any]
    base: Scenario
    folder: Path
    paths: tuple[str, ...]
    keys: tuple[tuple[str | int, ...], ...]
    parameters: tuple[Distribution | Levels, ...]
    samples: int
    metrics: tuple[str, ...]

    @cached_property
    def digest(self) -> str:
        """SHA-256 of the resolved sweep: the spec, the base scenario, the bytes of every file
        it names (a ``table`` input's CSV) and the wmrsim version; what a resumed study
        checks."""
        from wmrsim._version import version

        digest = hashlib.sha256(json.dumps(
            {"spec": self.spec.model_dump(), "base": self.raw, "wmrsim": version()},
            sort_keys=True, default=str).encode())
        for name in sorted(set(_named_files(self.raw))):
            path = self.folder / name
            digest.update(name.encode())
            digest.update(path.read_bytes() if path.is_file() else b"(missing)")
        return digest.hexdigest()

    def points(self, start: int, count: int) -> Any:
        """Rows ``start .. start + count - 1`` of the design (:func:`design_points`)."""
        design = self.spec.design
        return design_points(design.type, self.parameters, design.seed,
                             None if design.type == "grid" else self.samples, start, count,
                             second_order=design.second_order, levels=design.levels)

    def scenario(self, row: Any) -> Scenario:
        """The scenario with each parameter set to its value in ``row`` (validated)."""
        from wmrsim.validation import floats

        row = floats("row", row, f"{len(self.keys)} numbers, one per parameter")
        if row.shape != (len(self.keys),):
            raise ConfigError("row", Text(f"an array of shape {row.shape}"),
                              f"{len(self.keys)} numbers, one per parameter")
        data = self.raw
        defaults = self.base.model_dump()
        for keys, value in zip(self.keys, row, strict=True):
            data = set_key(data, defaults, keys, float(value))
        return parse_scenario(data)


#: The YAML words for what a document that is not a mapping holds.
_YAML_KINDS = {"list": "a list", "str": "a string", "int": "a number", "float": "a number",
               "bool": "true or false"}


def _check_base_file(path: Path, raw: Any) -> None:
    """Refuse, naming ``base`` and the file, a base file that is not a scenario: a document
    that is not a mapping (a YAML list, a string), or a sweep file (base, design,
    parameters)."""
    fix = ("a built-in scenario name (wmrsim scenarios) or a scenario file: a mapping of "
           "scenario keys (robot, friction, input, simulation, ...; docs/scenario-files.md)")
    if not isinstance(raw, dict):
        kind = _YAML_KINDS.get(type(raw).__name__, type(raw).__name__)
        raise ConfigError("base", Text(f"{path}, which holds {kind}, not a scenario"), fix)
    sweep_keys = sorted({"base", "design", "parameters"} & set(raw))
    if sweep_keys:
        raise ConfigError("base", Text(f"{path}, a sweep file ({', '.join(sweep_keys)}), not "
                                       "a scenario"), fix)


def load_sweep(source: str | Path | dict[str, Any]) -> Sweep:
    """Read (a path) or take (a mapping) a sweep and validate it; every error names its key.

    A file is read as scenario files are (:func:`wmrsim.io.formats.read_document`:
    YAML or JSON, UTF-8, at most 1 MB); its ``base`` file is relative to it.
    """
    from wmrsim.io.builtin import BUILTIN

    if isinstance(source, dict):
        data, folder = source, Path.cwd()
    else:
        path = existing_file(source, ".yaml/.yml/.json sweep file", "sweep")
        data, folder = read_document(path, "sweep file"), path.parent.resolve()
    if not isinstance(data, dict):
        raise ConfigError("sweep", Text(type(data).__name__), "a mapping with base, design and "
                          "parameters")
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as error:
        raise ConfigErrors([ConfigError(e.path, e.value, SWEEP_KEYS) if e.expected.startswith(
            "no such key") else e for e in config_errors(error).errors]) from None
    if spec.base in BUILTIN:
        raw = copy.deepcopy(BUILTIN[spec.base])
    else:
        base_path = existing_file(folder / spec.base, "built-in scenario name or a scenario "
                                  "file relative to the sweep file", "base")
        raw = read_document(base_path, "scenario file") or {}
        folder = base_path.resolve().parent
        _check_base_file(base_path, raw)
    try:
        base = parse_scenario(raw, source="base")
        with warnings.catch_warnings():  # the base's own notes are not the sweep's errors
            warnings.simplefilter("ignore", WmrsimWarning)
            build_run(base, folder)
    except ConfigError as error:
        raise error.under("base") from None
    grid = spec.design.type == "grid"
    for key, owner in (("second_order", "saltelli"), ("levels", "morris")):
        if key in spec.design.model_fields_set and spec.design.type != owner:
            raise ConfigError(f"design.{key}", getattr(spec.design, key),
                              f"nothing here: {key} is a {owner} design's")
    if not spec.parameters:
        raise ConfigError("parameters", {}, "at least one scenario key path to vary")
    if len(spec.parameters) > MAX_PARAMETERS:
        raise ConfigError("parameters", Text(f"{len(spec.parameters)} key paths"),
                          f"at most {MAX_PARAMETERS} parameters to vary")
    paths = tuple(spec.parameters)
    keys = tuple(key_path(path) for path in paths)
    for i, segments in enumerate(keys):  # robot.com[0] and robot.com[00]: one number
        if segments in keys[:i]:
            raise ConfigError(f"parameters.{paths[i]}", Text("a second key path to "
                                                             f"{_show(segments)}"),
                              "each number of the scenario once")
    parameters = tuple(_parameter(path, spec.parameters[path], grid) for path in paths)
    defaults = base.model_dump()
    errors = []
    for path, segments, parameter in zip(paths, keys, parameters, strict=True):
        for value in _probes(parameter):
            try:
                build_run(parse_scenario(set_key(raw, defaults, segments, value)), folder)
            except ConfigErrors as found:
                errors += [ConfigError(f"parameters.{path}", Text(f"a range reaching {value:g}"),
                                       f"values the scenario takes ({e.path}: {e.expected})")
                           for e in found.errors]
            except ConfigError as found:
                if found.path.startswith("parameters."):
                    raise
                errors.append(ConfigError(f"parameters.{path}",
                                          Text(f"a range reaching {value:g}"),
                                          f"values the scenario takes ({found.path}: "
                                          f"{found.expected})"))
    if errors:
        raise ConfigErrors(errors)
    samples = spec.design.samples
    if grid:
        from wmrsim.studies.designs import grid_size

        size = grid_size(parameters)
        if samples is not None and samples != size:
            raise ConfigError("design.samples", samples, f"nothing, or {size}: a grid's samples "
                              "are the product of its level counts")
        samples = size
    elif samples is None:
        meaning = {"saltelli": " (N base rows: the table has N (D + 2))",
                   "morris": " (trajectories of D + 1 rows)"}.get(spec.design.type, "")
        raise ConfigError("design.samples", None, f"a number of samples for a "
                          f"{spec.design.type} design{meaning}")
    samples = table_rows(spec.design.type, samples, len(parameters), spec.design.second_order)
    if not grid and samples > 2**50:  # (a grid's size: design_points names its levels)
        raise ConfigError("design.samples", spec.design.samples, "fewer: the table would have "
                          f"{samples:.3g} rows (at most 2^50)")
    design_points(spec.design.type, parameters, spec.design.seed, None if grid else samples,
                  0, 0, second_order=spec.design.second_order,
                  levels=spec.design.levels)  # the design's own checks (sobol sizes)
    metrics = check_metrics(spec.metrics, probe_metrics(base, folder))
    return Sweep(spec, raw, base, folder, paths, keys, parameters, samples, metrics)


__all__ = ["DESIGNS", "DesignSpec", "Sweep", "SweepSpec", "key_path", "load_sweep", "set_key"]
