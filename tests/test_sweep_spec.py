"""Sweep files (wmrsim.studies.spec): key paths into a scenario, validation by key, one
scenario per row of the design."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from wmrsim import ConfigError
from wmrsim.io.builtin import BUILTIN
from wmrsim.io.scenario import build_run, parse_scenario
from wmrsim.studies.spec import key_path, load_sweep, set_key

SPEC = {"base": "circle", "design": {"type": "sobol", "samples": 64, "seed": 7},
        "parameters": {"robot.mass": {"uniform": [5.0, 15.0]},
                       "robot.com[0]": {"uniform": [-0.1, 0.1]},
                       "input.wrench[2]": {"normal": [0.1, 0.01]}}}


def with_(**changes):
    """SPEC with top-level keys replaced."""
    return {**SPEC, **changes}


def test_key_paths_name_mappings_and_list_indices():
    assert key_path("robot.mass") == ("robot", "mass")
    assert key_path("robot.com[0]") == ("robot", "com", 0)
    assert key_path("wheels.motor.gear_ratio") == ("wheels", "motor", "gear_ratio")
    assert key_path("input.wrench[2]") == ("input", "wrench", 2)
    for bad in ("robot..mass", "robot.com[-1]", "1robot.mass", "robot.com[0", "", "robot mass"):
        with pytest.raises(ConfigError, match="parameters"):
            key_path(bad)


def test_setting_a_key_copies_the_scenario_and_takes_defaults_it_leaves_out():
    raw = {"robot": {"mass": 10.0}}
    defaults = parse_scenario(raw).model_dump()
    changed = set_key(raw, defaults, ("robot", "com", 1), 0.05)
    assert changed["robot"]["com"] == [0.0, 0.05] and raw == {"robot": {"mass": 10.0}}
    assert list(parse_scenario(changed).robot.com) == [0.0, 0.05]
    changed = set_key(raw, defaults, ("friction", "viscous"), 0.7)
    assert parse_scenario(changed).friction.viscous == 0.7
    for keys, match in (((("robot", "weight")), r"parameters.robot.weight.*com, .*mass"),
                        ((("robot", "com", 2)), r"robot.com\[2\].*index from 0 to 1"),
                        ((("robot",)), r"parameters.robot.*one number"),
                        ((("robot", "mass", 0)), r"robot.mass holding no list")):
        with pytest.raises(ConfigError, match=match):
            set_key(raw, defaults, keys, 1.0)


def test_each_row_is_the_base_scenario_with_its_parameters_set():
    sweep = load_sweep(SPEC)
    assert sweep.samples == 64 and sweep.paths == ("robot.mass", "robot.com[0]",
                                                   "input.wrench[2]")
    rows = sweep.points(10, 3)
    for row in rows:
        scenario = sweep.scenario(row)
        assert scenario.robot.mass == row[0] and list(scenario.robot.com) == [row[1], 0.0]
        run = build_run(scenario)
        assert run.model.robot.mass == row[0]
        np.testing.assert_array_equal(run.model.wrench.value, [1.0, 0.5, row[2]])
        base = BUILTIN["circle"]
        assert scenario.simulation.duration == base["simulation"]["duration"]
    np.testing.assert_array_equal(load_sweep(SPEC).points(10, 3), rows)  # one table per seed


def test_a_grid_sweep_has_the_product_of_its_levels():
    spec = with_(design={"type": "grid"},
                 parameters={"robot.mass": {"values": [5.0, 10.0]},
                             "input.wrench[2]": {"linspace": [0.0, 0.2, 5]}})
    sweep = load_sweep(spec)
    assert sweep.samples == 10
    table = sweep.points(0, 10)
    assert {tuple(row) for row in table} == {(m, w) for m in (5.0, 10.0)
                                             for w in np.linspace(0.0, 0.2, 5)}


def test_a_sweep_file_names_its_base_relative_to_itself(tmp_path):
    (tmp_path / "studies").mkdir()
    (tmp_path / "robot.yaml").write_text(yaml.safe_dump(BUILTIN["circle"]))
    sweep_file = tmp_path / "studies" / "mass.yaml"
    sweep_file.write_text(yaml.safe_dump(with_(base="../robot.yaml")))
    sweep = load_sweep(sweep_file)
    assert sweep.base.name == "circle" and sweep.folder == tmp_path.resolve()
    assert sweep.digest == load_sweep(sweep_file).digest != load_sweep(
        with_(design={"type": "sobol", "samples": 64, "seed": 8})).digest


def test_bad_sweeps_are_refused_by_key(tmp_path):
    bad_bytes = tmp_path / "latin1.yaml"
    bad_bytes.write_bytes(b"base: circle\n# \xe9\n")
    cases = [
        (with_(chunks=10), "chunks.*a sweep file has base, design"),
        (with_(design={"type": "sobol", "samples": True}), "design.samples"),
        (with_(parameters={"simulation.method": {"uniform": [0.0, 1.0]}}),
         "parameters.simulation.method"),
        (with_(design={"type": "sobol", "samples": 1000}), r"design.samples.*512 or 1024"),
        (with_(design={"type": "halton", "samples": 8}), "design.type"),
        (with_(design={"type": "random"}), "design.samples"),
        (with_(design={"type": "grid"}), r"parameters.robot.mass.uniform.*values"),
        (with_(parameters={"robot.mass": {"values": [1.0, 2.0]}}), r"robot.mass.values.*grid"),
        (with_(parameters={"robot.mass": {"uniform": [-1.0, 5.0]}}),
         r"parameters.robot.mass.*reaching -1.*robot.mass"),
        (with_(parameters={"robot.weight": {"uniform": [1.0, 5.0]}}), "parameters.robot.weight"),
        (with_(parameters={"robot.com[5]": {"uniform": [0.0, 0.1]}}), r"robot.com\[5\]"),
        (with_(parameters={"robot.mass": {"uniform": [1.0, 5.0], "normal": [3.0, 1.0]}}),
         "one key"),
        (with_(parameters={}), "at least one"),
        (with_(parameters={f"robot.com[{i}]": {"uniform": [0.0, 0.1]} for i in range(300)}),
         r"parameters.*300 key paths.*at most 256"),
        (with_(base="no-such-file.yaml"), "base"),
        (with_(chunk=0), "chunk"),
        (["base", "circle"], "sweep"),
        (bad_bytes, "UTF-8"),
    ]
    for spec, match in cases:
        with pytest.raises(ConfigError, match=match):
            load_sweep(spec)


@pytest.mark.parametrize(("document", "said"), [
    ({"base": "circle", "design": {"type": "random", "samples": 4},
      "parameters": {"robot.mass": {"uniform": [5, 15]}}},
     "a sweep file (base, design, parameters), not a scenario"),
    ([1, 2], "which holds a list, not a scenario"),
    ("circle", "which holds a string, not a scenario"),
])
def test_a_base_that_is_not_a_scenario_names_its_file(tmp_path, document, said):
    (tmp_path / "other.yaml").write_text(yaml.safe_dump(document))
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(with_(base="other.yaml")))
    with pytest.raises(ConfigError) as caught:
        load_sweep(tmp_path / "s.yaml")
    message = str(caught.value)
    assert message.startswith(f"base: got {tmp_path / 'other.yaml'}, ") and said in message
    assert "base.base" not in message
