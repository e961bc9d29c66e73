"""URDF import: the merged body's mass, centre of mass and yaw inertia against hand-computed
values, the inferred layouts, the warnings for common mistakes, and hostile files."""

from __future__ import annotations

import math
import sys
import warnings

import numpy as np
import pytest
from tests.conftest import invoke

from wmrsim.errors import ConfigError, WmrsimWarning
from wmrsim.io.scenario import prepare_run
from wmrsim.urdf import load

HALF_PI = repr(math.pi / 2)


def inertial(mass, diag, xyz="0 0 0", rpy="0 0 0"):
    ixx, iyy, izz = diag
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="{izz}"/></inertial>')


def link(name, body="", shape=""):
    return f'<link name="{name}">{body}{shape}</link>'


def joint(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis=None):
    axis_text = f'<axis xyz="{axis}"/>' if axis else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/>'
            f'<child link="{child}"/><origin xyz="{xyz}" rpy="{rpy}"/>{axis_text}</joint>')


def across(mass, radius, length=0.03):
    """A solid cylinder's moment about a diameter, m (3 r^2 + h^2) / 12 (kg m^2)."""
    return mass * (3 * radius**2 + length**2) / 12


def wheel(name, xyz, radius=0.05, mass=0.5, axis="0 1 0", rpy="0 0 0", parent="base_link"):
    """A solid-cylinder wheel whose cylinder (and inertia) are turned onto the joint's y axis."""
    turned = f"-{HALF_PI} 0 0"
    spin, side = 0.5 * mass * radius**2, across(mass, radius)
    return (link(name, inertial(mass, (side, side, spin), rpy=turned),
                 f'<collision><origin rpy="{turned}"/><geometry><cylinder radius="{radius}" '
                 f'length="0.03"/></geometry></collision>')
            + joint(f"{name}_joint", "continuous", parent, name, xyz, rpy, axis))


def urdf(tmp_path, *parts, name="robot.urdf"):
    path = tmp_path / name
    path.write_text('<?xml version="1.0"?>\n<robot name="test_bot">' + "".join(parts)
                    + "</robot>")
    return path


CHASSIS = link("base_link", inertial(4.0, (0.0333, 0.0567, 0.0833), xyz="0 0 0.05"),
               '<collision><origin xyz="0 0 0.05"/><geometry><box size="0.4 0.3 0.1"/>'
               '</geometry></collision>')
# the battery's tensor is written in a frame rolled by pi/2: its base-frame I_zz is its iyy
BATTERY = (link("battery", inertial(2.0, (0.001, 0.002, 0.0025), rpy=f"{HALF_PI} 0 0"),
                '<visual><geometry><box size="0.1 0.08 0.05"/></geometry></visual>')
           + joint("battery_joint", "fixed", "base_link", "battery", "0.1 0.05 0.08"))
CASTER = (link("caster", inertial(0.1, (1.6e-5, 1.6e-5, 1.6e-5)),
               '<collision><geometry><sphere radius="0.02"/></geometry></collision>')
          + joint("caster_joint", "fixed", "base_link", "caster", "0.15 0 -0.03"))


def differential_bot(tmp_path, battery=BATTERY, **wheels):
    return urdf(tmp_path, link("base_footprint"),
                joint("footprint_joint", "fixed", "base_footprint", "base_link", "0 0 0.05"),
                CHASSIS, battery, wheel("left_wheel", "-0.05 0.17 0", **wheels),
                wheel("right_wheel", "-0.05 -0.17 0", **wheels), CASTER)


def test_a_differential_robot_with_a_battery_and_a_caster_merges_by_hand(tmp_path):
    imported = load(differential_bot(tmp_path))
    robot, layout = imported.robot, imported.layout
    # by hand: masses and planar positions in base_link (chassis, battery, wheels, caster)
    side = 0.5 * (3 * 0.05**2 + 0.03**2) / 12     # a wheel's own yaw moment: about a diameter
    parts = [(4.0, 0.0, 0.0, 0.0833), (2.0, 0.1, 0.05, 0.002), (0.5, -0.05, 0.17, side),
             (0.5, -0.05, -0.17, side), (0.1, 0.15, 0.0, 1.6e-5)]
    mass = 7.1
    cx, cy = 0.165 / 7.1, 0.1 / 7.1          # (2 * 0.1 - 0.05 + 0.1 * 0.15) / m, 2 * 0.05 / m
    inertia = sum(own + m * ((x - cx) ** 2 + (y - cy) ** 2) for m, x, y, own in parts)
    # the same about B first (Steiner once more): I_B - m |c - B|^2
    about_b = sum(own + m * ((x + 0.05) ** 2 + y**2) for m, x, y, own in parts)
    assert about_b - mass * ((cx + 0.05) ** 2 + cy**2) == pytest.approx(inertia, rel=1e-12)
    assert robot.mass == pytest.approx(mass, rel=1e-14)
    # B is the axle's midpoint, 5 cm behind base_link
    assert robot.com == pytest.approx((cx + 0.05, cy), rel=1e-12)
    assert robot.inertia == pytest.approx(inertia, rel=1e-12)
    assert layout.name == "differential"
    assert [w.position for w in layout.wheels] == [(0.0, 0.17), (0.0, -0.17)]
    assert layout.radii.tolist() == [0.05, 0.05]
    assert layout.inertias == pytest.approx([0.5 * 0.5 * 0.05**2] * 2, rel=1e-12)  # m r^2 / 2
    assert imported.joint_signs == (1, 1)
    assert imported.reference.tolist() == [-0.05, 0.0]
    assert imported.warnings == ()          # a sphere's three equal moments are no placeholder
    # footprint: the chassis box and the wheels' cylinders about B
    # (the wheels' cylinders lie along y: half their 3 cm length past the half-track)
    assert robot.footprint == pytest.approx((2 * 0.25, 2 * (0.17 + 0.015)), rel=1e-12)


def test_the_yaml_is_a_runnable_scenario_with_the_same_robot_and_its_sources(tmp_path):
    # the battery on the centre line: y_bc = 0, so equal torques drive straight (x_bc != 0)
    central = BATTERY.replace('xyz="0.1 0.05 0.08"', 'xyz="0.1 0 0.08"')
    imported = load(differential_bot(tmp_path, battery=central))
    assert imported.robot.com[1] == 0.0
    text = imported.to_yaml()
    assert "# kg: the sum over 5 links (base_link 4, battery 2, left_wheel 0.5" in text
    assert "parallel axis" in text and "only I_zz" in text
    assert "link 'left_wheel' collision cylinder" in text
    path = tmp_path / "robot.yaml"
    path.write_text(text)
    scenario, run = prepare_run(str(path))
    assert scenario.robot.mass == imported.robot.mass
    assert scenario.robot.inertia == imported.robot.inertia
    assert tuple(scenario.robot.com) == imported.robot.com
    assert run.model.layout.spin_matrix.tolist() == imported.layout.spin_matrix.tolist()
    # the placeholder input excites the robot enough that a log of it identifies the URDF's
    # robot again (URDF -> scenario -> run -> identify, the README's round trip)
    result = invoke("run", str(path), "--out", str(tmp_path / "run"), "--no-animation",
                    "--no-figures", "--quiet")
    assert result.exit_code == 0, result.output
    found = invoke("identify", str(tmp_path / "run" / "trajectory.csv"), "--out",
                   str(tmp_path / "identified"), "--bootstrap", "0")
    assert found.exit_code == 0, found.output
    import json

    record = json.loads((tmp_path / "identified" / "identification.json").read_text())
    assert record["mass"]["value"] == pytest.approx(imported.robot.mass, rel=1e-6)
    assert record["inertia"]["value"] == pytest.approx(imported.robot.inertia, rel=1e-6)
    assert record["com"]["value"][0] == pytest.approx(imported.robot.com[0], rel=1e-6)
    assert abs(record["com"]["value"][1]) < 1e-9


def test_a_four_wheel_skid_steer_is_inferred_about_the_wheels_centroid(tmp_path):
    path = urdf(tmp_path, link("base_link", inertial(20.0, (0.3, 0.5, 0.7))),
                *(wheel(name, xyz, radius=0.1, mass=1.0) for name, xyz in (
                    ("rl", "-0.15 0.25 0"), ("fr", "0.35 -0.25 0"), ("fl", "0.35 0.25 0"),
                    ("rr", "-0.15 -0.25 0"))))
    imported = load(path)
    assert imported.layout.name == "skid-steer-4"
    assert [w.joint for w in imported.wheels] == ["fl_joint", "fr_joint", "rr_joint", "rl_joint"]
    assert imported.scenario["wheels"]["half_wheelbase"] == pytest.approx(0.25, rel=1e-12)
    assert imported.scenario["wheels"]["half_track"] == pytest.approx(0.25, rel=1e-12)
    assert imported.reference.tolist() == pytest.approx([0.1, 0.0], abs=1e-15)
    assert imported.robot.mass == 24.0
    # chassis at (-0.1, 0) from B; wheels at (+-0.25, +-0.25); own I_zz 0.7 and 4 x 0.0004
    assert imported.robot.com == pytest.approx((-0.1 * 20 / 24, 0.0), abs=1e-15)
    cx = -0.1 * 20 / 24
    expected = 0.7 + 4 * across(1.0, 0.1) + 20 * (-0.1 - cx) ** 2 + 4 * 1.0 * (
        (0.25 - cx) ** 2 + 0.25**2) / 2 + 4 * 1.0 * ((-0.25 - cx) ** 2 + 0.25**2) / 2
    assert imported.robot.inertia == pytest.approx(expected, rel=1e-12)
    assert type(prepare_run(_write(tmp_path, imported))[1].model).__name__ == "SkidSteer"


def _write(tmp_path, imported):
    path = tmp_path / "imported.yaml"
    path.write_text(imported.to_yaml())
    return str(path)


def test_axes_set_by_a_rounded_rpy_are_warned_about_and_their_sign_kept(tmp_path):
    # the common style: each wheel joint rolled so that its z axis is the axle; 1.57 for pi/2
    left = (link("left", inertial(0.5, (0.0004, 0.0004, 0.000625)),
                 '<collision><geometry><cylinder radius="0.05" length="0.03"/></geometry>'
                 '</collision>')
            + joint("left_joint", "continuous", "base_link", "left", "0 0.2 0", "-1.57 0 0",
                    "0 0 1"))
    right = (link("right", inertial(0.5, (0.0004, 0.0004, 0.000625)),
                  '<collision><geometry><cylinder radius="0.05" length="0.03"/></geometry>'
                  '</collision>')
             + joint("right_joint", "continuous", "base_link", "right", "0 -0.2 0", "1.57 0 0",
                     "0 0 1"))
    with pytest.warns(WmrsimWarning) as caught:
        imported = load(urdf(tmp_path, link("base_link", inertial(5.0, (0.1, 0.1, 0.2))),
                             left, right))
    messages = [str(w.message) for w in caught]
    assert any("joint 'left_joint' origin rpy: the roll -1.57 is 0.0008 rad from -pi/2" in m
               for m in messages)
    assert any("joint 'right_joint': its axis is tilted 0.046 deg out of the ground plane" in m
               for m in messages)
    assert imported.layout.name == "differential"
    # left: R_x(-pi/2) z = +y, positive spin rolls forward; right: R_x(+pi/2) z = -y
    assert imported.joint_signs == (1, -1)
    assert "wheel 2 turns against joint 'right_joint''s positive angle" in imported.to_yaml()
    # the spin inertia about the (projected) axle: izz of the rolled tensor
    assert imported.layout.inertias == pytest.approx([0.000625] * 2, rel=1e-6)


def test_common_inertia_mistakes_are_warned_about_not_fixed(tmp_path):
    chassis = link("base_link", inertial(5.0, (1e-3, 1e-3, 1e-3)),
                   '<visual><geometry><box size="0.4 0.3 0.1"/></geometry></visual>')
    bare = link("lidar", shape='<visual><geometry><cylinder radius="0.04" length="0.05"/>'
                               '</geometry></visual>') + joint("lidar_joint", "fixed",
                                                               "base_link", "lidar", "0 0 0.2")
    zero = link("bumper", inertial(0.3, (0, 0, 0))) + joint("bumper_joint", "fixed",
                                                           "base_link", "bumper", "0.2 0 0")
    # written for a cylinder along z, never turned onto the y axle: izz is not the spin moment
    unturned = (link("left", inertial(0.5, (0.0004, 0.0004, 0.000625)),
                     '<collision><geometry><cylinder radius="0.05" length="0.03"/></geometry>'
                     '</collision>')
                + joint("left_joint", "continuous", "base_link", "left", "0 0.2 0", axis="0 1 0"))
    impossible = link("mast", inertial(1.0, (0.01, 0.01, 0.05))) + joint(
        "mast_joint", "fixed", "base_link", "mast", "0 0 0.3")
    parts = (chassis, bare, zero, unturned, impossible, wheel("right", "0 -0.2 0"))
    with pytest.raises(ConfigError, match=r"link 'mast' inertial/inertia: got principal "
                       r"moments 0\.01, 0\.01, 0\.05 kg m\^2; .*I_1 \+ I_2 >= I_3.*"
                       r"--repair-inertia"), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        load(urdf(tmp_path, *parts))
    with pytest.warns(WmrsimWarning) as caught:
        imported = load(urdf(tmp_path, *parts), repair_inertia=True)
    text = "\n".join(str(w.message) for w in caught)
    assert "link 'base_link': ixx = iyy = izz = 0.001 kg m^2, a placeholder" in text
    assert "link 'lidar' has geometry but no <inertial>: counted as massless" in text
    assert "link 'bumper': zero inertia with mass 0.3 kg" in text
    assert "link 'left': its moment about the wheel axis (0.0004 kg m^2) is not its largest" \
        in text
    assert "link 'mast': its inertia tensor (principal moments 0.01, 0.01, 0.05 kg m^2) is " \
        "one no body has; --repair-inertia replaced it" in text
    assert imported.warnings == tuple(str(w.message) for w in caught)
    assert imported.layout.inertias[0] == pytest.approx(0.0004)  # used as written
    assert imported.robot.mass == pytest.approx(5 + 0.3 + 0.5 + 1.0 + 0.5)


def test_a_swivel_caster_and_a_world_joint_are_not_drive_wheels(tmp_path):
    swivel = (link("caster_fork", inertial(0.2, (1e-4, 1e-4, 2e-4)))
              + joint("caster_swivel", "continuous", "base_link", "caster_fork", "0.2 0 -0.02",
                      axis="0 0 1")
              + link("caster_wheel", inertial(0.1, (2e-5, 2e-5, 3e-5)))
              + joint("caster_wheel_joint", "continuous", "caster_fork", "caster_wheel",
                      "-0.02 0 -0.02", axis="0 1 0"))
    world = link("world") + joint("world_joint", "floating", "world", "base_link")
    imported = load(urdf(tmp_path, world, link("base_link", inertial(3.0, (0.1, 0.1, 0.15))),
                         wheel("left_wheel", "0 0.15 0"), wheel("right_wheel", "0 -0.15 0"),
                         swivel))
    assert [w.joint for w in imported.wheels] == ["left_wheel_joint", "right_wheel_joint"]
    assert imported.robot.mass == pytest.approx(3.0 + 1.0 + 0.3)
    assert imported.robot.com == pytest.approx(((0.2 * 0.2 + 0.1 * 0.18) / 4.3, 0.0), abs=1e-15)
    assert "caster_swivel" in imported.notes["casters"]
    assert "world" in imported.notes["detached"]


def test_holonomic_layouts_are_named_and_can_keep_b_at_the_base_link(tmp_path):
    corners = [("fl", "0.3 0.25 0"), ("fr", "0.3 -0.15 0"), ("rr", "-0.1 -0.15 0"),
               ("rl", "-0.1 0.25 0")]
    path = urdf(tmp_path, link("base_link", inertial(10.0, (0.1, 0.1, 0.2))),
                *(wheel(name, xyz) for name, xyz in corners))
    with pytest.raises(ConfigError, match="only two coaxial wheels .* or four in two coaxial") \
            as refused:
        load(path, layout=None, wheel_joints=["fl_joint", "fr_joint", "rr_joint"])
    assert "fl_joint at (0.3, 0.25) m" in str(refused.value)
    centred = load(path, layout="mecanum-4")
    assert centred.layout.name == "mecanum-4" and centred.reference.tolist() == [0.1, 0.05]
    kept = load(path, layout="mecanum-4", reference="base-link")
    assert kept.layout.name == "custom" and kept.reference.tolist() == [0.0, 0.0]
    # the same wheels, moved by B's offset: H differs only in the yaw column
    shift = np.array([0.1, 0.05])
    for a, b in zip(kept.layout.wheels, centred.layout.wheels, strict=True):
        assert np.allclose(a.position, np.array(b.position) + shift)
        assert (a.beta, a.gamma, a.kind) == (b.beta, b.gamma, b.kind)
    # from the base link: the chassis at its origin, the wheels' 2 kg at their centroid
    assert kept.robot.com == pytest.approx((2 * 0.1 / 12, 2 * 0.05 / 12), rel=1e-12)
    assert centred.robot.com == pytest.approx((2 * 0.1 / 12 - 0.1, 2 * 0.05 / 12 - 0.05),
                                              rel=1e-12)
    prepare_run(_write(tmp_path, kept))
    with pytest.raises(ConfigError, match="reference: got 'base-link'; expected axle: the "
                                          "differential model"):
        load(differential_bot(tmp_path), reference="base-link")


def test_omni_3_is_fitted_from_three_wheels_120_degrees_apart(tmp_path):
    parts = []
    for k, turn in enumerate((math.pi / 2, math.pi / 2, -math.pi / 2)):
        a = 2 * math.pi * k / 3
        # the joint frame turned by a + pi/2: its y axle points at the centre, so a positive
        # angle rolls along the counter-clockwise tangent; by a - pi/2 the other way
        parts.append(wheel(f"w{k}", f"{0.2 * math.cos(a)!r} {0.2 * math.sin(a)!r} 0",
                           rpy=f"0 0 {a + turn!r}"))
    imported = load(urdf(tmp_path, link("base_link", inertial(6.0, (0.1, 0.1, 0.12))), *parts),
                    layout="omni-3")
    assert imported.layout.name == "omni-3"
    assert imported.scenario["wheels"]["radius"] == pytest.approx(0.2, rel=1e-12)
    assert imported.joint_signs == (1, 1, -1)


def test_xacro_is_expanded_when_the_package_is_there_and_explained_when_not(tmp_path,
                                                                            monkeypatch):
    pytest.importorskip("xacro", reason="xacro (pip install xacro) expands .xacro files")
    text = ('<?xml version="1.0"?><robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro">'
            '<xacro:property name="r" value="0.05"/><xacro:arg name="track" default="0.2"/>'
            + CHASSIS + wheel("left", "0 $(arg track) 0").replace('radius="0.05"',
                                                                   'radius="${r}"')
            + wheel("right", "0 -$(arg track) 0") + "</robot>")
    really = tmp_path / "robot.urdf"
    really.write_text(text)
    with pytest.warns(WmrsimWarning, match="robot.urdf is xacro, not plain URDF: expanded"):
        imported = load(really, xacro_args={"track": "0.25"})
    assert imported.scenario["wheels"]["half_track"] == pytest.approx(0.25)
    monkeypatch.setitem(sys.modules, "xacro", None)
    with pytest.raises(ConfigError, match="xacro package is not installed: pip install xacro"):
        load(really)


HOSTILE = [
    ("<robot name='x'><link name='a'/>", "well-formed XML"),
    ('<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaa"><!ENTITY b "&a;&a;&a;">]>'
     '<robot name="&b;"><link name="a"/></robot>', "without a DOCTYPE or entities"),
    ("<sdf><model/></sdf>", "got a <sdf> root element; expected a URDF: a <robot> root"),
    ("<robot name='x'></robot>", "a URDF with links"),
    ("<robot name='x'><link name='a'/><link name='a'/></robot>", "unique link names"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='nan'/></inertial></link>"
     "</robot>", "inertial/mass value: got 'nan'; expected 1 number (kg), finite"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='-2'/></inertial></link>"
     "</robot>", "a mass >= 0 kg"),
    ("<robot name='x'><link name='base_link'/><link name='w'/>"
     "<joint name='j' type='continuous'><parent link='base_link'/><child link='w'/>"
     "<origin xyz='a b c'/></joint></robot>", "joint 'j' origin xyz: got 'a b c'; expected 3"),
    ("<robot name='x'><link name='base_link'/>"
     "<joint name='j' type='fixed'><parent link='base_link'/><child link='ghost'/></joint>"
     "</robot>", "joint 'j' child: got 'ghost'; expected the name of a link"),
    ("<robot name='x'><link name='base_link'/><link name='a'/><link name='b'/>"
     "<joint name='j1' type='fixed'><parent link='base_link'/><child link='b'/></joint>"
     "<joint name='j2' type='fixed'><parent link='a'/><child link='b'/></joint></robot>",
     "a URDF is a tree"),
    ("<robot name='x'><link name='base_link'/><link name='a'/>"
     "<joint name='j' type='hinge'><parent link='base_link'/><child link='a'/></joint>"
     "</robot>", "joint 'j' type: got 'hinge'; expected one of fixed"),
    ("<robot name='x'><link name='base_link'/><link name='a'/>"
     "<joint name='j' type='continuous'><parent link='base_link'/><child link='a'/>"
     "<axis xyz='0 0 0'/></joint></robot>", "a non-zero axis direction"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='1'/>"
     "<inertia ixx='1' ixy='0' ixz='0' iyy='-1' iyz='0' izz='1'/></inertial></link></robot>",
     "a positive semi-definite inertia tensor"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='1'/>"
     "<inertia ixx='1' ixy='0' ixz='0' iyy='1' iyz='0' izz='1'/></inertial></link></robot>",
     "wheels: got no drive wheels"),
]


@pytest.mark.parametrize(("text", "expected"), HOSTILE)
def test_broken_files_are_refused_naming_the_element(tmp_path, text, expected):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError, match=None) as refused:
        load(path)
    assert expected in str(refused.value)


def test_bad_bytes_sizes_and_options_are_refused(tmp_path, monkeypatch):
    from wmrsim.io import urdf as module

    path = tmp_path / "latin.urdf"
    path.write_bytes(b'<?xml version="1.0" encoding="utf-8"?><robot name="caf\xe9"></robot>')
    with pytest.raises(ConfigError, match="well-formed XML"):
        load(path)
    good = differential_bot(tmp_path)
    monkeypatch.setattr(module, "MAX_URDF_BYTES", 100)
    with pytest.raises(ConfigError, match="a URDF of at most 100 bytes"):
        load(good)
    monkeypatch.undo()
    for kwargs, expected in [
        ({"reference": "centre"}, "reference: got 'centre'; expected one of axle, base-link"),
        ({"layout": "tricycle"}, "layout: got 'tricycle'"),
        ({"wheel_radius": -1.0}, "wheel_radius"),
        ({"wheel_radius": float("nan")}, "wheel_radius"),
        ({"base_link": "chassis"}, "base_link: got 'chassis'; expected a link of this URDF, "
                                   "e.g. base_footprint, base_link"),
        ({"wheel_joints": ["battery_joint"]}, "continuous or revolute joints of this URDF: "
                                             "left_wheel_joint"),
        ({"wheel_joints": ["left_wheel_joint"] * 2}, "each joint once"),
        ({"wheel_joints": "left_wheel_joint"}, "a list of joint names"),
        ({"layout": "omni-3"}, "a layout of 2 wheels (omni-3 has 3)"),
    ]:
        with pytest.raises(ConfigError) as refused:
            load(good, **kwargs)
        assert expected in str(refused.value), (kwargs, str(refused.value))


def test_mesh_wheels_need_a_radius_and_take_one(tmp_path):
    mesh = '<visual><geometry><mesh filename="package://bot/wheel.stl"/></geometry></visual>'
    parts = [link("base_link", inertial(3.0, (0.1, 0.1, 0.15)))]
    for name, y in (("left", 0.15), ("right", -0.15)):
        parts.append(link(name, inertial(0.4, (0.0002, 0.0003, 0.0002)), mesh)
                     + joint(f"{name}_joint", "continuous", "base_link", name, f"0 {y} 0",
                             axis="0 1 0"))
    path = urdf(tmp_path, *parts)
    with pytest.raises(ConfigError, match="no cylinder or sphere; give --wheel-radius"):
        load(path)
    imported = load(path, wheel_radius=0.07)
    assert imported.layout.radii.tolist() == [0.07, 0.07]
    assert "--wheel-radius" in imported.notes["wheels.wheel_radius"]


def test_the_command_writes_yaml_on_stdout_and_messages_on_stderr(tmp_path):
    path = differential_bot(tmp_path)
    result = invoke("import-urdf", str(path))
    assert result.exit_code == 0, result.output
    assert result.stdout.startswith("# wmrsim ") and "layout: \"differential\"" in result.stdout
    assert "test_bot: 7.1 kg" in result.stderr and "test_bot: 7.1 kg" not in result.stdout
    out = tmp_path / "robot.yaml"
    assert invoke("import-urdf", str(path), "--out", str(out)).exit_code == 0
    assert out.read_text() == result.stdout
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot")
    refused = invoke("import-urdf", str(bad), "--out", str(out))
    assert refused.exit_code == 2 and "well-formed XML" in refused.stderr
    assert out.read_text() == result.stdout          # nothing written is lost
    same = invoke("import-urdf", str(path), "--out", str(path))
    assert same.exit_code == 2 and "ending in .yaml" in same.stderr
    assert invoke("import-urdf", str(path), "--xacro-arg", "nonsense").exit_code == 2


MORE_HOSTILE = [
    ("<robot name='x'><link name='base_link'/><link name='a'/>"
     "<joint name='ja' type='fixed'><parent link='a'/><child link='base_link'/></joint>"
     "<joint name='jb' type='fixed'><parent link='base_link'/><child link='a'/></joint>"
     "</robot>", "forming a loop"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='4_0'/></inertial></link>"
     "</robot>", "plain decimal numbers"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='1'/></inertial>"
     "<inertial><mass value='2'/></inertial></link></robot>", "one <inertial>"),
    ("<robot name='x'><link name='base_link'><visual><geometry><box size='1 -1 1'/>"
     "</geometry></visual></link></robot>", "a size >= 0 m"),
    ("<robot name='x'><link name='base_link'><inertial><mass value='1'/><inertia ixx='1e308' "
     "ixy='0' ixz='0' iyy='1e308' iyz='0' izz='1e308'/></inertial></link></robot>",
     "of at most 1e+12 in size"),
    ("<robot><link name='base_link'/></robot>", "robot: missing; expected a name attribute"),
]


@pytest.mark.parametrize(("text", "expected"), MORE_HOSTILE)
def test_more_broken_files_are_refused(tmp_path, text, expected):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ConfigError) as refused:
        load(path)
    assert expected in str(refused.value)


def test_a_utf16_file_is_read_and_its_doctype_refused(tmp_path):
    good = differential_bot(tmp_path).read_text()
    utf16 = tmp_path / "utf16.urdf"
    utf16.write_bytes(good.replace('encoding="utf-8"', "").replace(
        '<?xml version="1.0"?>', '<?xml version="1.0" encoding="UTF-16"?>').encode("utf-16"))
    assert load(utf16).robot.mass == pytest.approx(7.1)
    entity = tmp_path / "entity.urdf"
    entity.write_bytes(('<?xml version="1.0" encoding="UTF-16"?><!DOCTYPE r [<!ENTITY x '
                        'SYSTEM "file:///etc/passwd">]><robot name="x"><link name="a">&x;'
                        '</link></robot>').encode("utf-16"))
    with pytest.raises(ConfigError, match="without a DOCTYPE or entities"):
        load(entity)


def test_suspended_wheels_revolute_wheels_and_a_floating_root(tmp_path):
    """Wheels below a prismatic suspension are wheels; revolute wheel joints count when
    named; a world link above a floating joint is not the robot."""
    parts = [link("world"), joint("float", "floating", "world", "chassis"),
             link("chassis", inertial(6.0, (0.1, 0.1, 0.2)))]
    for name, y in (("left", 0.2), ("right", -0.2)):
        parts.append(link(f"{name}_arm", inertial(0.2, (1e-4, 1e-4, 1.2e-4)))
                     + joint(f"{name}_suspension", "prismatic", "chassis", f"{name}_arm",
                             f"0 {y} -0.05", axis="0 0 1"))
        parts.append(wheel(f"{name}_wheel", "0 0 0", parent=f"{name}_arm"))
    imported = load(urdf(tmp_path, *parts))
    assert imported.layout.name == "differential"
    assert imported.robot.mass == pytest.approx(6.0 + 2 * 0.2 + 2 * 0.5)
    assert "left_suspension" in imported.notes["held"]
    revolute = urdf(tmp_path, link("base_link", inertial(5.0, (0.1, 0.1, 0.2))),
                    wheel("l", "0 0.2 0").replace('type="continuous"', 'type="revolute"'),
                    wheel("r", "0 -0.2 0").replace('type="continuous"', 'type="revolute"'),
                    name="revolute.urdf")
    with pytest.raises(ConfigError, match="no drive wheels"):
        load(revolute)
    assert load(revolute, wheel_joints=["l_joint", "r_joint"]).layout.name == "differential"
    same = urdf(tmp_path, link("base_link", inertial(5.0, (0.1, 0.1, 0.2))),
                wheel("a", "0 0.2 0"), wheel("b", "0 0.2 0"), name="same.urdf")
    with pytest.raises(ConfigError, match="joints 'a_joint' and 'b_joint' at the same place"):
        load(same)


def test_the_scenario_always_passes_its_own_checks(tmp_path):
    """A name that is no scenario name falls back to the file's; the placeholder start
    accelerates straight ahead at 0.2 m/s^2 (a sideways centre of mass, the wheels' spin
    and a skid-steer's rolling resistance included); a skid-steer's step suits its tyres."""
    path = differential_bot(tmp_path)
    path.write_text(path.read_text().replace('name="test_bot"', 'name="робот"'))
    imported = load(path)
    assert imported.scenario["name"] == "robot"
    from wmrsim.io.urdf import start_torques
    from wmrsim.sim.simulate import simulate_differential

    run = simulate_differential(imported.robot, imported.layout,
                                start_torques(imported.robot, imported.layout),
                                duration=0.5, dt=1e-3)
    assert run.zeta_dot[0] == pytest.approx([0.2, 0.0, 0.0], abs=1e-12)
    skid = urdf(tmp_path, link("base_link", inertial(30.0, (0.5, 0.8, 1.2))),
                *(wheel(n, xyz, radius=0.1, mass=1.0) for n, xyz in (
                    ("fl", "0.25 0.2 0"), ("fr", "0.25 -0.2 0"), ("rr", "-0.25 -0.2 0"),
                    ("rl", "-0.25 0.2 0"))), name="skid.urdf")
    scenario = load(skid).scenario
    assert scenario["simulation"]["dt"] < 0.005
    scenario["input"] = {"wheel_torques": scenario["input"]["wheel_torques"]["offset"]}
    scenario["simulation"].update(duration=0.5, output_dt=None)
    _, run = prepare_run(scenario)
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore")
        trajectory = run.model.simulate(run.eta0, run.zeta0, run.options)
    assert trajectory.zeta[-1, 0] == pytest.approx(0.1, rel=0.05)    # 0.2 m/s^2 for 0.5 s


def test_out_never_replaces_a_device_or_pipe(tmp_path):
    import os

    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    result = invoke("import-urdf", str(differential_bot(tmp_path)), "--out", str(fifo))
    assert result.exit_code == 2 and "a device, a pipe or a socket" in result.stderr
    assert fifo.is_fifo()
    assert invoke("import-urdf", str(differential_bot(tmp_path)), "--out", "").exit_code == 2


def test_the_nearest_valid_inertia_is_the_projection_onto_physical_moments():
    from wmrsim.io.urdf import nearest_inertia

    turn = np.array([[0.6, -0.8, 0.0], [0.8, 0.6, 0.0], [0.0, 0.0, 1.0]])
    # moments (1, 1, 3) break the triangle inequality: the nearest valid moments lie on the
    # face lambda_3 = lambda_1 + lambda_2, the point (1, 1, 3) - (-1/3) (1, 1, -1)
    fixed = nearest_inertia(turn @ np.diag([1.0, 1.0, 3.0]) @ turn.T)
    assert fixed == pytest.approx(turn @ np.diag([4 / 3, 4 / 3, 8 / 3]) @ turn.T, abs=1e-12)
    # a negative moment: the nearest valid moments clip it to zero, (0, 1, 1)
    assert nearest_inertia(np.diag([-0.1, 1.0, 1.0])) == pytest.approx(
        np.diag([0.0, 1.0, 1.0]), abs=1e-12)
    valid = np.diag([0.002, 0.003, 0.004])
    assert nearest_inertia(valid) == pytest.approx(valid, abs=1e-15)  # a valid one unchanged


def test_repair_inertia_imports_a_robot_whose_tiny_link_is_off_by_round_off(tmp_path):
    antenna = (link("antenna", inertial(0.001, (-1e-11, 1e-8, 1e-8)))
               + joint("antenna_joint", "fixed", "base_link", "antenna", "0 0 0.3"))
    path = urdf(tmp_path, link("base_footprint"),
                joint("footprint_joint", "fixed", "base_footprint", "base_link", "0 0 0.05"),
                CHASSIS, BATTERY, wheel("left_wheel", "-0.05 0.17 0"),
                wheel("right_wheel", "-0.05 -0.17 0"), CASTER, antenna)
    refused = invoke("import-urdf", str(path))
    assert refused.exit_code == 2 and "--repair-inertia" in refused.stderr
    assert "'antenna'" in refused.stderr
    with pytest.warns(WmrsimWarning, match="antenna"):
        result = invoke("import-urdf", str(path), "--repair-inertia")
    assert result.exit_code == 0, result.output
    assert "link 'antenna'" in result.stderr and "changed by 1e-11 kg m^2" in result.stderr
    with pytest.warns(WmrsimWarning, match="antenna"):
        repaired = load(path, repair_inertia=True)
    plain = load(differential_bot(tmp_path))  # the same robot without the antenna
    assert repaired.robot.mass == pytest.approx(plain.robot.mass + 0.001, rel=1e-12)
    # the antenna's own yaw moment, repaired to 1e-8, and its offset from the centre of mass
    assert repaired.robot.inertia == pytest.approx(plain.robot.inertia, rel=1e-3)


def test_the_placeholder_input_turns_a_skid_steer_both_ways(tmp_path):
    """Its turning part beats the tyres' resistance to skidding, mu sum N_i |x_i|."""
    from wmrsim.io.urdf import TURN_MARGIN, turn_torques
    from wmrsim.physics.skid_steer import SkidFriction, wheel_loads

    skid = urdf(tmp_path, link("base_link", inertial(30.0, (0.5, 0.8, 1.2))),
                *(wheel(n, xyz, radius=0.1, mass=1.0) for n, xyz in (
                    ("fl", "0.25 0.2 0"), ("fr", "0.25 -0.2 0"), ("rr", "-0.25 -0.2 0"),
                    ("rl", "-0.25 0.2 0"))), name="skid.urdf")
    imported = load(skid)
    turn = turn_torques(imported.robot, imported.layout)
    # the moment those torques make, H^T tau_w, against the closed form of the resistance
    resisted = SkidFriction().mu * np.sum(wheel_loads(imported.robot, imported.layout) * 0.25)
    assert (imported.layout.spin_matrix.T @ turn)[2] == pytest.approx(TURN_MARGIN * resisted,
                                                                     rel=1e-12)
    _, run = prepare_run(imported.scenario)
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("ignore")
        trajectory = run.model.simulate(run.eta0, run.zeta0, run.options)
    psi, r = trajectory.eta[:, 2], trajectory.zeta[:, 2]
    assert np.ptp(psi) > 1.0                                   # it turns (it was 0.01 rad)
    assert r.max() > 0.05 and r.min() < -0.05                  # both ways
    from wmrsim.physics.wheels import differential

    assert turn_torques(imported.robot, differential()).tolist() == [0.0, 0.0]  # rolls round


@pytest.mark.skipif(sys.platform == "win32", reason="address-space limits are POSIX")
def test_a_xacro_file_expands_under_a_tighter_memory_limit_than_its_own(tmp_path):
    """The expansion's child lowers its address space to XACRO_MEMORY, never above a limit
    it inherited (raising a hard limit is refused, and the child would not start)."""
    pytest.importorskip("xacro", reason="xacro (pip install xacro) expands .xacro files")
    import resource
    import subprocess

    from wmrsim.io.urdf import XACRO_MEMORY

    source = tmp_path / "bot.xacro"
    source.write_text(differential_bot(tmp_path).read_text())
    limit = XACRO_MEMORY - 2**28  # below the expansion's own

    def tighter() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    done = subprocess.run([sys.executable, "-m", "wmrsim", "import-urdf", str(source)],
                          capture_output=True, text=True, timeout=120, preexec_fn=tighter)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Traceback" not in done.stderr and "test_bot: 7.1 kg" in done.stderr


def test_unequal_tiny_moments_are_no_placeholder(tmp_path):
    """Three moments of 1e-12, 1e-12 and 2e-12 kg m^2 are not 'ixx = iyy = izz' (an
    absolute tolerance of allclose's default 1e-8 would call them equal)."""
    tiny = link("tag", inertial(1e-6, (1e-12, 1e-12, 2e-12))) + joint(
        "tag_joint", "fixed", "base_link", "tag", "0 0 0.3")
    imported = load(urdf(tmp_path, CHASSIS, wheel("left", "0 0.2 0"), wheel("right",
                                                                          "0 -0.2 0"), tiny))
    assert not [w for w in imported.warnings if "'tag'" in w]
