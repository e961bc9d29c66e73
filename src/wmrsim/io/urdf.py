"""URDF import: a robot description to a wmrsim robot, wheel layout and scenario.

The planar model of a URDF robot, as :func:`load` builds it:

- **Body.** Every link rigidly attached to the base link (fixed joints, in
  either direction of the tree) is merged with the wheels and casters into one
  planar body: the total mass, the centre of mass and the yaw inertia about it,

      m = sum m_k,   c = sum m_k c_k / m,
      I_cz = sum [ (R_k I_k R_k^T)_zz + m_k ((c_k,x - c_x)^2 + (c_k,y - c_y)^2) ]

  (each link's inertia tensor ``I_k`` rotated into the base frame by ``R_k``,
  then moved to the common centre of mass by the parallel-axis theorem). Only
  ``I_zz`` of the 3-D tensor is kept, and the centre of mass's height is only
  reported: the model is planar.
- **Wheels.** A ``continuous`` joint whose axis lies in the ground plane is a
  wheel. Its link (with the links fixed to it) keeps its mass and yaw inertia
  in the body; its inertia about the joint axis becomes the wheel's spin
  inertia ``J`` of the drive train (SPEC, "Drive train"). A continuous joint
  with a vertical axis is a caster's swivel: its links join the body as
  placed at zero angle, and their wheels are passive. The wheel's radius is
  that of a cylinder (or sphere) of its collision geometry, else of its visual
  geometry, else ``wheel_radius``.
- **Layout.** Two coaxial drive wheels are a ``differential`` drive and four
  in two coaxial pairs a ``skid-steer-4``; three or four wheels of another
  pattern need the layout named (``omni-3``, ``mecanum-4``: their rollers are
  not in a URDF). B is the drive axle's midpoint (the centroid of the wheels
  for four), or the base link's origin with ``reference="base-link"`` for a
  holonomic layout, and the centre of mass is expressed from B in the base
  link's axes (x forward, y left).

What public descriptions often get wrong is warned about, never silently
fixed: placeholder inertias (three equal tiny moments, or none with a mass),
moments that break the triangle inequality, links with geometry but no
``<inertial>``, a wheel whose largest moment is not about its axle, angles
written as a rounded ``pi/2`` (``1.57``), a wheel axis tilted out of the ground
plane, a ``.urdf`` that is really xacro. Broken files (not XML, a number that
is not a number, a joint to a missing link, a loop, a negative mass) are
:class:`~wmrsim.errors.ConfigError` s that name the element.
"""

from __future__ import annotations

import io
import json
import logging
import math
import re
import warnings
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wmrsim.errors import MAX_LISTED, MISSING, ConfigError, Text, WmrsimWarning
from wmrsim.io.formats import existing_file
from wmrsim.physics.robot import Robot
from wmrsim.physics.wheels import MAX_WHEELS, PRESETS, Wheel, WheelLayout, preset

if TYPE_CHECKING:
    from lxml import etree

#: Largest URDF (or xacro) file read, in bytes (the largest public descriptions are ~2 MB).
MAX_URDF_BYTES = 20_000_000
#: Most links (and joints) of one description.
MAX_LINKS = 10_000
#: Where B goes: the drive axle's midpoint, or the base link's origin.
REFERENCES = ("axle", "base-link")
#: An axis this close to the ground plane (|z| below it) is a wheel's; this close to
#: vertical (|z| above 1 - it) a caster swivel's.
AXIS_TOLERANCE = 0.02
#: Wheels this far apart (m), relative to the robot's size, are at "the same" place.
PLACE_TOLERANCE = 1e-3
#: A moment of inertia at or below this (kg m^2), equal on all three axes, is a placeholder.
PLACEHOLDER_INERTIA = 1e-3
#: The XML namespace of xacro macros.
XACRO_NAMESPACE = "http://www.ros.org/wiki/xacro"

_UNITS = {"xyz": "m", "rpy": "rad", "radius": "m", "length": "m", "size": "m",
          "value": "kg", "ixx": "kg m^2", "ixy": "kg m^2", "ixz": "kg m^2", "iyy": "kg m^2",
          "iyz": "kg m^2", "izz": "kg m^2"}


# ---------------------------------------------------------------- results


@dataclass(frozen=True)
class FoundWheel:
    """A wheel found in the description, in the base link's frame.

    Attributes
    ----------
    joint, link : str
        The continuous joint and its child link.
    centre : ndarray (3,)
        The joint's origin, m.
    axis : ndarray (3,)
        The joint's axis, a unit vector; a positive joint angle turns about it.
    radius : float
        m.
    radius_source : str
        Where the radius came from, in words.
    inertia : float
        Spin inertia about the joint axis, kg m^2 (the wheel's links).
    mass : float
        kg (the wheel's links).
    """

    joint: str
    link: str
    centre: np.ndarray
    axis: np.ndarray
    radius: float
    radius_source: str
    inertia: float
    mass: float

    @property
    def drive(self) -> np.ndarray:
        """The planar direction a positive spin rolls the wheel: ``axis x z`` (unit)."""
        d = np.array([self.axis[1], -self.axis[0]])
        return d / np.linalg.norm(d)


@dataclass(frozen=True)
class UrdfImport:
    """A URDF robot as wmrsim models it.

    Attributes
    ----------
    robot : Robot
        Mass (kg), yaw inertia about the centre of mass (kg m^2), centre of mass
        from B (m), footprint (m).
    layout : WheelLayout
        The drive wheels about B, wmrsim's numbering.
    scenario : dict
        A runnable scenario (robot, wheels, a placeholder input, simulation),
        as a scenario file holds it.
    wheels : tuple of FoundWheel
        The drive wheels in the layout's order, as the URDF places them.
    joint_signs : tuple of int
        +1 where the URDF joint's positive angle is wmrsim's positive spin,
        -1 where it is the opposite (an axis pointing the other way).
    reference : ndarray (2,)
        B in the base link's frame, m.
    notes : dict
        Where each number came from, by scenario key, in words.
    warnings : tuple of str
        What looked wrong in the description (also issued as WmrsimWarning).
    """

    robot: Robot
    layout: WheelLayout
    scenario: dict[str, Any]
    wheels: tuple[FoundWheel, ...]
    joint_signs: tuple[int, ...]
    reference: np.ndarray
    notes: dict[str, str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    source: str = ""

    def to_yaml(self) -> str:
        """The scenario as YAML text, each number's origin in a comment above it."""
        return scenario_yaml(self)


@dataclass(frozen=True)
class _Part:
    """One link's mass properties in the base frame: mass (kg), centre of mass (m),
    inertia tensor about its centre of mass in base axes (kg m^2)."""

    link: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


# ---------------------------------------------------------------- reading


def _safe(text: Any, limit: int = 80) -> str:
    """A name from the file as a message or comment shows it: printable, bounded."""
    text = "".join(c if c.isprintable() else "?" for c in str(text))
    return text if len(text) <= limit else text[: limit - 3] + "..."


@contextmanager
def _quiet_yourdfpy() -> Iterator[None]:
    """yourdfpy logs what it finds odd; wmrsim says it in its own words instead."""
    logger = logging.getLogger("yourdfpy")
    level = logger.level
    logger.setLevel(logging.CRITICAL + 1)
    try:
        yield
    finally:
        logger.setLevel(level)


def _is_xacro(root: etree._Element) -> bool:
    """Whether a parsed document uses xacro: its namespace, or ``${...}`` / ``$(...)``."""
    if XACRO_NAMESPACE in (root.nsmap or {}).values():
        return True
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.startswith(f"{{{XACRO_NAMESPACE}}}"):
            return True
        if any("${" in value or "$(" in value for value in element.attrib.values()):
            return True
    return False


#: How long (s) and how much memory (bytes) a xacro expansion may take.
XACRO_SECONDS, XACRO_MEMORY = 120, 4 * 2**30
_XACRO_SCRIPT = """
import json, sys, warnings
warnings.simplefilter("ignore")
import xacro
document = xacro.process_file(sys.argv[1], mappings=json.loads(sys.argv[2]))
sys.stdout.buffer.write(document.toxml(encoding="utf-8"))
"""


def _limit_memory() -> None:  # pragma: no cover - runs in the child process
    """Lower the child's address space to :data:`XACRO_MEMORY`, never above the limits it
    inherited (raising a hard limit fails for a user, and the child would not start)."""
    import resource

    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    ceiling = min([XACRO_MEMORY, *(limit for limit in (soft, hard)
                                   if limit != resource.RLIM_INFINITY)])
    resource.setrlimit(resource.RLIMIT_AS, (ceiling, hard))


def _expand_xacro(path: Path, args: Mapping[str, str]) -> bytes:
    """The URDF a xacro file expands to, through the ``xacro`` package, in a child process
    bounded in time (:data:`XACRO_SECONDS`) and memory (:data:`XACRO_MEMORY`): a few
    nested macros can expand to millions of links."""
    import subprocess
    import sys

    try:
        import xacro  # noqa: F401 - is it there?
    except ImportError:
        raise ConfigError("file", str(path), "a URDF; this is xacro, and the xacro package is "
                          "not installed: pip install xacro (or pip install wmrsim[xacro]), "
                          f"or expand it first: xacro {path.name} > robot.urdf") from None
    limit = _limit_memory if sys.platform != "win32" else None
    try:
        done = subprocess.run([sys.executable, "-c", _XACRO_SCRIPT, str(path),
                               json.dumps(dict(args))], capture_output=True,
                              timeout=XACRO_SECONDS, preexec_fn=limit)  # noqa: PLW1509
    except subprocess.TimeoutExpired:
        raise ConfigError("file", str(path), f"a xacro file that expands within "
                          f"{XACRO_SECONDS} s (its macros may nest without end)") from None
    except (OSError, subprocess.SubprocessError) as error:  # the child could not start
        raise ConfigError("file", str(path), f"a xacro file this machine can expand (its "
                          f"expansion could not start: {error}; expand it with xacro "
                          f"{path.name} > robot.urdf, then import the URDF)") from None
    if done.returncode == 0:
        return done.stdout
    lines = [line for line in done.stderr.decode("utf-8", "replace").splitlines()
             if line.strip()]
    reason = _safe(lines[-1] if lines else f"exit status {done.returncode}", 300)
    if "MemoryError" in reason or done.returncode < 0:
        reason = f"it ran out of its {XACRO_MEMORY // 2**30} GiB (or was killed)"
    lowered = reason.lower()
    hint = (" ($(find ...) needs a ROS installation: expand it where ROS is, xacro "
            f"{path.name} > robot.urdf, then import the URDF)"
            if any(word in lowered for word in ("find", "package", "ament", "rospkg"))
            else "")
    if "recursion" in lowered:
        reason = "macros that call themselves without end"
    raise ConfigError("file", str(path), f"a xacro file the xacro package can expand: "
                      f"{reason}{hint}")


def _xml_reason(error: Exception) -> str:
    """lxml's message without its internal location and advice."""
    text = re.sub(r"\s*\(<string>, line \d+\)", "", str(error))
    text = text.replace(", use XML_PARSE_HUGE option", "")
    if "not proper UTF-8" in text or "Input is not proper" in text:
        text += " (save the file as UTF-8)"
    return _safe(text, 200)


def _parse_xml(data: bytes, path: Path) -> etree._Element:
    """The root element, parsed strictly (any encoding the file declares); no DOCTYPE,
    entities or network (a URDF has none of them)."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False,
                             remove_comments=True, remove_pis=True, load_dtd=False)
    try:
        root = etree.fromstring(data, parser=parser)
    except etree.XMLSyntaxError as error:
        raise ConfigError("file", str(path), f"well-formed XML (a URDF): "
                          f"{_xml_reason(error)}") from None
    except ValueError as error:  # e.g. an encoding declaration lxml cannot honour
        raise ConfigError("file", str(path), f"XML text (a URDF): {_xml_reason(error)}") \
            from None
    if root is None:
        raise ConfigError("file", str(path), "a URDF: a <robot> root element")
    tree = root.getroottree()
    if tree.docinfo.doctype or tree.docinfo.internalDTD is not None or any(
            isinstance(node, etree._Entity) for node in root.iter()):
        raise ConfigError("file", str(path), "a URDF without a DOCTYPE or entities (robot "
                          "descriptions have none; entity expansion is refused)")
    return root


#: A number as URDF writes it: plain ASCII decimal, optional exponent (no ``4_0``, no hex).
_NUMBER = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?|[+-]?(inf|nan)", re.I)
#: Largest magnitude of each kind of number (SI): a robot's, not an overflow's.
_BOUNDS = {"xyz": 1e6, "rpy": 1e6, "radius": 1e6, "length": 1e6, "size": 1e6,
           "value": 1e9, "multiplier": 1e6, "offset": 1e6}
_INERTIA_BOUND = 1e12


def _numbers(element: etree._Element, attribute: str, count: int, where: str,
             default: str | None = None) -> np.ndarray:
    """``count`` finite numbers from an attribute, else an error naming the element."""
    text = element.get(attribute, default)
    key = f"{where} {attribute}"
    unit = _UNITS.get(attribute, "")
    expected = f"{count} number{'s' * (count > 1)} ({unit})" if unit else \
        f"{count} number{'s' * (count > 1)}"
    if text is None:
        raise ConfigError(key, MISSING, expected)
    parts = text.split()
    if len(parts) != count or not all(_NUMBER.fullmatch(part) for part in parts):
        raise ConfigError(key, _safe(text, 120), f"{expected}, plain decimal numbers")
    values = np.array([float(part) for part in parts], dtype=float)
    bound = _BOUNDS.get(attribute, _INERTIA_BOUND)
    if not np.all(np.isfinite(values)):
        raise ConfigError(key, _safe(text, 120), f"{expected}, finite")
    if np.any(np.abs(values) > bound):
        raise ConfigError(key, _safe(text, 120), f"{expected} of at most {bound:g} in size")
    return values


def _element_name(element: etree._Element, kind: str, index: int) -> str:
    name = element.get("name")
    return f"{kind} {_safe(name)!r}" if name else f"{kind} #{index + 1}"


#: The numeric attributes of URDF elements, checked before yourdfpy reads them:
#: (path below a link or joint, attribute, count, default, sign) with sign ``+`` for > 0,
#: ``0`` for >= 0, ``""`` for any.
_LINK_NUMBERS = (
    ("inertial/origin", "xyz", 3, "0 0 0", ""), ("inertial/origin", "rpy", 3, "0 0 0", ""),
    ("inertial/mass", "value", 1, None, "0"),
    *(("inertial/inertia", key, 1, "0", "") for key in ("ixx", "ixy", "ixz", "iyy", "iyz",
                                                         "izz")),
    *((f"{part}/origin", key, 3, "0 0 0", "") for part in ("visual", "collision")
      for key in ("xyz", "rpy")),
    *((f"{part}/geometry/cylinder", "radius", 1, None, "+") for part in ("visual", "collision")),
    *((f"{part}/geometry/cylinder", "length", 1, None, "0") for part in ("visual", "collision")),
    *((f"{part}/geometry/sphere", "radius", 1, None, "+") for part in ("visual", "collision")),
    *((f"{part}/geometry/box", "size", 3, None, "0") for part in ("visual", "collision")),
)
_JOINT_NUMBERS = (("origin", "xyz", 3, "0 0 0", ""), ("origin", "rpy", 3, "0 0 0", ""),
                  ("axis", "xyz", 3, "1 0 0", ""), ("mimic", "multiplier", 1, "1", ""),
                  ("mimic", "offset", 1, "0", ""))
#: Elements of which a link or a joint has at most one.
_SINGLE = {"link": ("inertial", "inertial/origin", "inertial/mass", "inertial/inertia"),
           "joint": ("parent", "child", "origin", "axis", "limit", "mimic", "dynamics")}
_JOINT_TYPES = ("fixed", "continuous", "revolute", "prismatic", "floating", "planar")


def _check_numbers(element: etree._Element, table: Sequence[tuple[str, str, int, str | None,
                                                                   str]],
                   where: str) -> list[str]:
    notes: list[str] = []
    for sub, attribute, count, default, sign in table:
        for found in element.findall(sub):
            values = _numbers(found, attribute, count, f"{where} {sub}", default)
            if sign == "+" and np.any(values <= 0):
                raise ConfigError(f"{where} {sub} {attribute}", float(values.min()),
                                  f"a positive {attribute} ({_UNITS.get(attribute, '')})")
            if sign == "0" and np.any(values < 0):
                what = "mass" if attribute == "value" else attribute
                raise ConfigError(f"{where} {sub} {attribute}", float(values.min()),
                                  f"a {what} >= 0 {_UNITS.get(attribute, '')}".rstrip())
            if attribute == "rpy":
                notes += _rounded_angles(values, f"{where} {sub}")
    return notes


def _named(element: etree._Element, kind: str, index: int, seen: set[str]) -> str:
    """The element's name in messages; refused without a name or with one already in
    ``seen`` (which it joins)."""
    where = _element_name(element, kind, index)
    name = element.get("name")
    if not name:
        raise ConfigError(where, MISSING, "a name attribute")
    if name in seen:
        raise ConfigError(where, Text(f"a second {kind} of that name"), f"unique {kind} names")
    seen.add(name)
    return where


def _check_single(element: etree._Element, kind: str, where: str) -> None:
    for sub in _SINGLE[kind]:
        if len(element.findall(sub)) > 1:
            raise ConfigError(f"{where} {sub}", Text(f"{len(element.findall(sub))} <"
                                                     f"{sub.split('/')[-1]}> elements"),
                              f"one <{sub.split('/')[-1]}> (the others would be ignored)")


def _check_elements(root: etree._Element) -> list[str]:
    """Check names, references and every number of the tree; return the rounded-angle
    warnings."""
    if root.tag != "robot":
        raise ConfigError("file", Text(f"a <{_safe(root.tag)}> root element"),
                          "a URDF: a <robot> root element")
    if not root.get("name"):
        raise ConfigError("robot", MISSING, "a name attribute on <robot>")
    links = root.findall("link")
    joints = root.findall("joint")
    if len(links) > MAX_LINKS or len(joints) > MAX_LINKS:
        raise ConfigError("robot", Text(f"{len(links):,} links and {len(joints):,} joints"),
                          f"a robot description of at most {MAX_LINKS:,} links")
    if not links:
        raise ConfigError("robot", Text("no <link> elements"), "a URDF with links")
    names: set[str] = set()
    notes: list[str] = []
    for index, link in enumerate(links):
        where = _named(link, "link", index, names)
        _check_single(link, "link", where)
        notes += _check_numbers(link, _LINK_NUMBERS, where)
    parent_of: dict[str, tuple[str, str]] = {}   # child link -> (joint, parent link)
    joint_names: set[str] = set()
    for index, joint in enumerate(joints):
        where = _named(joint, "joint", index, joint_names)
        name = joint.get("name")
        _check_single(joint, "joint", where)
        if joint.get("type") not in _JOINT_TYPES:
            raise ConfigError(f"{where} type", _safe(joint.get("type")) if joint.get("type")
                              else MISSING, f"one of {', '.join(_JOINT_TYPES)}")
        ends = []
        for end in ("parent", "child"):
            element = joint.find(end)
            link = None if element is None else element.get("link")
            if link is None:
                raise ConfigError(f"{where} {end}", MISSING, f"a <{end} link=...> element")
            if link not in names:
                raise ConfigError(f"{where} {end}", _safe(link), "the name of a link of this "
                                  "file")
            ends.append(link)
        if ends[0] == ends[1]:
            raise ConfigError(f"{where} child", _safe(ends[1]), "a link other than its parent")
        if ends[1] in parent_of:
            raise ConfigError(f"{where} child", _safe(ends[1]), "a link that no other joint "
                              f"has as its child (joint {_safe(parent_of[ends[1]][0])!r} "
                              "does): a URDF is a tree")
        parent_of[ends[1]] = (name, ends[0])
        notes += _check_numbers(joint, _JOINT_NUMBERS, where)
        for element in joint.findall("axis"):
            if not np.any(_numbers(element, "xyz", 3, f"{where} axis", "1 0 0")):
                raise ConfigError(f"{where} axis xyz", element.get("xyz"), "a non-zero "
                                  "axis direction")
    _check_loops(parent_of)
    return notes


def _check_loops(parent_of: Mapping[str, tuple[str, str]]) -> None:
    """Refuse joints that close a loop (each link has one parent, so walking up from any
    link must end at a root)."""
    done: set[str] = set()
    for start in parent_of:
        path: list[str] = []
        seen: set[str] = set()
        link = start
        while link in parent_of and link not in done:
            if link in seen:
                loop = path[path.index(link):]
                joints = ", ".join(_safe(parent_of[item][0]) for item in loop[:8])
                raise ConfigError("joints", Text(f"{joints} forming a loop"), "a URDF whose "
                                  "joints form a tree (no link is its own ancestor)")
            seen.add(link)
            path.append(link)
            link = parent_of[link][1]
        done.update(path)


def _rounded_angles(rpy: np.ndarray, where: str) -> list[str]:
    """Warnings for angles within 0.01 rad of a multiple of pi/2 but not on it (``1.57``)."""
    found = []
    for name, angle in zip(("roll", "pitch", "yaw"), rpy, strict=True):
        quarter = round(angle / (math.pi / 2))
        off = abs(angle - quarter * math.pi / 2)
        if quarter != 0 and 1e-6 < off < 0.01:
            exact = {1: "pi/2", -1: "-pi/2", 2: "pi", -2: "-pi"}.get(quarter, f"{quarter}*pi/2")
            found.append(f"{where} rpy: the {name} {angle:g} is {off:.2g} rad from {exact}, "
                         f"tilting what it places by {math.degrees(off):.2g} deg (write "
                         f"{exact} as {quarter * math.pi / 2:.17g}, or ${{{exact}}} in xacro)")
    return found


def read_urdf(path: str | Path,
              xacro_args: Mapping[str, str] | None = None) -> tuple[Any, list[str]]:
    """Read and check a URDF (or xacro) file: the :class:`yourdfpy.URDF` and the warnings.

    Refused, naming the file or the element: a missing or unreadable file, one
    over :data:`MAX_URDF_BYTES`, xacro without the xacro package, XML that is
    not well formed or has a DOCTYPE, a root other than ``<robot>``, a number
    that is not a plain finite number, duplicate names or elements, a joint to
    a missing link, a link that is the child of two joints, joints that form a
    loop, a negative mass or size.
    """
    path = existing_file(path, "URDF file")
    size = path.stat().st_size
    if size > MAX_URDF_BYTES:
        raise ConfigError("file", Text(f"{path} ({size:,} bytes)"),
                          f"a URDF of at most {MAX_URDF_BYTES:,} bytes")
    if xacro_args is not None and (not isinstance(xacro_args, Mapping) or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in xacro_args.items())):
        raise ConfigError("xacro_args", xacro_args, "a mapping of argument names to text "
                          "values, e.g. {'wheel_radius': '0.05'}")
    data = path.read_bytes()
    notes: list[str] = []
    root = _parse_xml(data, path)
    if path.suffix.lower() == ".xacro" or _is_xacro(root):
        if path.suffix.lower() != ".xacro":
            notes.append(f"{_safe(path.name)} is xacro, not plain URDF: expanded with the "
                         "xacro package (name it .urdf.xacro, or expand it first)")
        data = _expand_xacro(path, xacro_args or {})
        if len(data) > MAX_URDF_BYTES:
            raise ConfigError("file", Text(f"{path} (expands to {len(data):,} bytes)"),
                              f"a URDF of at most {MAX_URDF_BYTES:,} bytes")
        root = _parse_xml(data, path)
    elif xacro_args:
        raise ConfigError("xacro_args", dict(xacro_args), "no xacro arguments: this file is "
                          "plain URDF")
    notes += _check_elements(root)
    import yourdfpy
    from lxml import etree

    try:
        with _quiet_yourdfpy():
            urdf = yourdfpy.URDF.load(io.BytesIO(etree.tostring(root)), build_scene_graph=False,
                                      load_meshes=False, load_collision_meshes=False)
    except (ValueError, TypeError, AttributeError, KeyError, IndexError) as error:
        raise ConfigError("file", str(path), f"a URDF yourdfpy can read: "
                          f"{_safe(error, 200)}") from None
    return urdf, notes


# ---------------------------------------------------------------- the tree


def _matrix(transform: np.ndarray | None) -> np.ndarray:
    return np.eye(4) if transform is None else np.asarray(transform, dtype=float)


@dataclass
class _Tree:
    """Each link's pose in the base frame (joints at zero) and the part it belongs to."""

    pose: dict[str, np.ndarray]
    role: dict[str, str]          # "body", "wheel", "caster", "held", or "detached"
    owner: dict[str, str]         # the joint a wheel's or a held part's links hang from
    held: list[str]               # revolute / prismatic joints held at zero
    detached: list[str]           # links beyond a floating or planar joint


def _walk(urdf: Any, base: str, drive_joints: Sequence[str] | None) -> _Tree:
    """Place every link reachable from ``base`` and say what it is."""
    below: dict[str, list[Any]] = {}
    above: dict[str, Any] = {}
    for joint in urdf.robot.joints:
        below.setdefault(joint.parent, []).append(joint)
        above[joint.child] = joint
    pose = {base: np.eye(4)}
    role = {base: "body"}
    owner: dict[str, str] = {}
    held: list[str] = []
    detached: list[str] = []
    # up the tree from the base: the links it hangs from, joined by fixed joints
    link = base
    while link in above:
        joint = above[link]
        if joint.type in ("floating", "planar"):
            detached.append(joint.parent)
            break
        parent = joint.parent
        pose[parent] = pose[link] @ np.linalg.inv(_matrix(joint.origin))
        if joint.type != "fixed":
            held.append(joint.name)
        role[parent], link = "body", parent
        for sibling in below.get(parent, []):
            if sibling.child != link and sibling.child not in pose:
                _down(sibling, pose, role, owner, held, detached, below, "body", None,
                      drive_joints)
    for joint in below.get(base, []):
        _down(joint, pose, role, owner, held, detached, below, "body", None, drive_joints)
    return _Tree(pose, role, owner, held, detached)


def _down(joint: Any, pose: dict, role: dict, owner: dict, held: list, detached: list,
          below: dict, parent_role: str, parent_owner: str | None,
          drive_joints: Sequence[str] | None) -> None:
    """Place ``joint``'s child and its subtree (iteratively: a deep chain is no recursion)."""
    stack = [(joint, parent_role, parent_owner)]
    while stack:
        joint, up_role, up_owner = stack.pop()
        child = joint.child
        if child in pose:  # reached twice: impossible in a checked tree
            continue
        if joint.type in ("floating", "planar"):
            detached.append(child)
            continue
        pose[child] = pose[joint.parent] @ _matrix(joint.origin)
        kind, who = up_role, up_owner
        named = drive_joints is not None and joint.name in drive_joints
        # a wheel hangs from the body, or from a part held at zero (a suspension, an arm)
        if (joint.type == "continuous" or named) and up_role in ("body", "held"):
            axis = pose[joint.parent][:3, :3] @ _matrix(joint.origin)[:3, :3] @ _axis(joint)
            wanted = drive_joints is None or named
            if abs(axis[2]) > 1 - AXIS_TOLERANCE:
                kind, who = "caster", joint.name
            elif abs(axis[2]) < AXIS_TOLERANCE and wanted:
                kind, who = "wheel", joint.name
            elif abs(axis[2]) < AXIS_TOLERANCE:
                kind, who = "caster", joint.name   # a passive wheel: not a drive wheel
            else:
                kind, who = "held", joint.name
                held.append(joint.name)
        elif joint.type in ("revolute", "prismatic", "continuous") and up_role == "body":
            kind, who = "held", joint.name
            held.append(joint.name)
        role[child] = kind
        if who is not None:
            owner[child] = who
        stack.extend((sub, kind, who) for sub in below.get(child, []))


def _axis(joint: Any) -> np.ndarray:
    axis = np.array([1.0, 0.0, 0.0]) if joint.axis is None else np.asarray(joint.axis, float)
    axis = axis / np.max(np.abs(axis))  # (no overflow in the norm of a 1e300 component)
    return axis / np.linalg.norm(axis)


# ---------------------------------------------------------------- mass properties


def nearest_inertia(tensor: np.ndarray) -> np.ndarray:
    """The physically valid inertia tensor nearest to ``tensor`` (3 x 3, kg m^2) in the
    Frobenius norm, with the same principal axes.

    A body's principal moments are ``(b + c, a + c, a + b)`` with ``a, b, c >= 0`` its
    second moments of mass along the axes (``a = integral x^2 dm``), which is exactly
    the moments being non-negative and obeying the triangle inequality. So the nearest
    valid moments are ``M s`` for the non-negative least-squares ``s`` of
    ``M s = lambda``, ``M = [[0, 1, 1], [1, 0, 1], [1, 1, 0]]``; a rotation keeps the
    norm, so this is the nearest tensor too.
    """
    from scipy.optimize import nnls

    symmetric = 0.5 * (tensor + tensor.T)
    moments, axes = np.linalg.eigh(symmetric)
    sums = np.ones((3, 3)) - np.eye(3)
    seconds, _ = nnls(sums, moments)
    return (axes * (sums @ seconds)) @ axes.T


def _valid_inertia(tensor: np.ndarray) -> bool:
    """Whether ``tensor``'s principal moments are >= 0 and obey the triangle inequality
    (to round-off)."""
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    scale = max(float(np.max(np.abs(moments))), 1e-300)
    return bool(moments[0] >= -1e-9 * scale and moments[0] + moments[1] >= moments[2] * (1 - 1e-6))


def link_part(link: Any, pose: np.ndarray, warn: list[str], repair: bool = False
              ) -> _Part | None:
    """A link's mass, centre of mass and inertia tensor in base axes; None without mass.

    ``pose`` is the link frame in the base frame (4 x 4). The URDF tensor is
    about the centre of mass in the ``<inertial><origin>`` frame, so in base
    axes it is ``R I R^T`` with ``R`` the inertial frame's rotation. With
    ``repair``, a tensor no body can have is replaced by :func:`nearest_inertia`
    (a warning says by how much).
    """
    name = _safe(link.name)
    inertial = link.inertial
    if inertial is None or inertial.mass is None:
        if link.visuals or link.collisions:
            warn.append(f"link {name!r} has geometry but no <inertial>: counted as massless "
                        "(add its mass and inertia to the URDF)")
        return None
    mass = float(inertial.mass)
    frame = pose @ _matrix(inertial.origin)
    tensor = np.zeros((3, 3)) if inertial.inertia is None else np.asarray(inertial.inertia, float)
    spherical = any(shape.geometry is not None and shape.geometry.sphere is not None
                    for shape in [*link.collisions, *link.visuals])
    if repair and mass > 0 and np.all(np.isfinite(tensor)) and not _valid_inertia(tensor):
        fixed = nearest_inertia(tensor)
        change = float(np.linalg.norm(fixed - tensor))
        size = max(float(np.linalg.norm(tensor)), 1e-300)
        moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
        warn.append(f"link {name!r}: its inertia tensor (principal moments "
                    f"{', '.join(f'{m:.6g}' for m in moments)} kg m^2) is one no body has; "
                    f"--repair-inertia replaced it by the nearest valid one, changed by "
                    f"{change:.3g} kg m^2 ({change / size:.2g} of its size)")
        tensor = fixed
    _check_inertia(name, mass, tensor, spherical, warn)
    rotation = frame[:3, :3]
    return _Part(link.name, mass, frame[:3, 3], rotation @ tensor @ rotation.T)


def _check_inertia(name: str, mass: float, tensor: np.ndarray, spherical: bool,
                   warn: list[str]) -> None:
    """Errors for impossible tensors, warnings for the placeholders descriptions carry
    (three equal moments are a placeholder unless the link is a sphere)."""
    if mass == 0.0:
        return
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    scale = max(float(np.max(np.abs(moments))), 1e-300)
    if moments[0] < -1e-9 * scale:
        raise ConfigError(f"link {name!r} inertial/inertia", Text(
            f"principal moments {', '.join(f'{m:.6g}' for m in moments)}"),
            "a positive semi-definite inertia tensor (kg m^2): no negative moment (or import "
            "with --repair-inertia, which uses the nearest valid tensor and says by how much)")
    diagonal = np.diag(tensor)
    if not np.any(tensor):
        warn.append(f"link {name!r}: zero inertia with mass {mass:g} kg, a placeholder (its "
                    "own yaw inertia counts as 0; give its real tensor)")
    elif (not spherical and np.allclose(diagonal, diagonal[0], rtol=1e-9, atol=0.0)
          and not np.any(tensor - np.diag(diagonal)) and diagonal[0] <= PLACEHOLDER_INERTIA):
        warn.append(f"link {name!r}: ixx = iyy = izz = {diagonal[0]:g} kg m^2, a placeholder "
                    "inertia (used as written; compute it from the part's shape and mass)")
    if moments[0] + moments[1] < moments[2] * (1 - 1e-6):
        raise ConfigError(f"link {name!r} inertial/inertia", Text(
            f"principal moments {', '.join(f'{m:.6g}' for m in moments)} kg m^2"),
            "moments that obey the triangle inequality, I_1 + I_2 >= I_3, as every body's do "
            "(or import with --repair-inertia, which uses the nearest valid tensor and says "
            "by how much)")


def merge_parts(parts: Sequence[_Part]) -> tuple[float, np.ndarray, float]:
    """The merged body: total mass (kg), centre of mass (3,) m, yaw inertia about it (kg m^2).

    ``I_cz = sum [(R_k I_k R_k^T)_zz + m_k ((c_k,x - c_x)^2 + (c_k,y - c_y)^2)]``: each
    part's own moment about the vertical plus the parallel-axis term.
    """
    mass = float(sum(part.mass for part in parts))
    if not mass > 0:
        raise ConfigError("robot.mass", mass, "links with mass: the URDF's <inertial> "
                          "blocks give the robot no mass")
    com = sum(part.mass * part.com for part in parts) / mass
    inertia = float(sum(part.inertia[2, 2] + part.mass * float(np.sum((part.com[:2] - com[:2])
                                                                       ** 2))
                        for part in parts))
    return mass, com, inertia


def spin_inertia(parts: Sequence[_Part], centre: np.ndarray, axis: np.ndarray) -> float:
    """Moment of inertia of ``parts`` about the line through ``centre`` along ``axis``
    (kg m^2): ``a^T I a`` plus each part's mass times its squared distance from the line."""
    total = 0.0
    for part in parts:
        offset = part.com - centre
        distance2 = float(offset @ offset - (offset @ axis) ** 2)
        total += float(axis @ part.inertia @ axis) + part.mass * max(distance2, 0.0)
    return total


# ---------------------------------------------------------------- wheels


def _wheel_radius(links: Sequence[Any], tree: _Tree, axis: np.ndarray,
                  warn: list[str]) -> tuple[float, str] | None:
    """The largest cylinder or sphere radius of the wheel's collision geometry, else of
    its visual geometry: (radius m, its origin in words), or None."""
    for kind in ("collisions", "visuals"):
        best: tuple[float, str] | None = None
        for link in links:
            for shape in getattr(link, kind):
                geometry = shape.geometry
                if geometry is None:
                    continue
                where = f"link {_safe(link.name)!r} {kind[:-1]}"
                if geometry.cylinder is not None:
                    radius = float(geometry.cylinder.radius)
                    along = (tree.pose[link.name] @ _matrix(shape.origin))[:3, 2]
                    tilt = math.degrees(math.acos(min(1.0, abs(float(along @ axis)))))
                    if tilt > 1.0:
                        warn.append(f"{where} cylinder: its axis is {tilt:.3g} deg from the "
                                    "wheel's joint axis, so its radius may not be the rolling "
                                    "radius (rotate the cylinder, or give --wheel-radius)")
                    found = (radius, f"{where} cylinder")
                elif geometry.sphere is not None:
                    found = (float(geometry.sphere.radius), f"{where} sphere")
                else:
                    continue
                if best is None or found[0] > best[0]:
                    best = found
        if best is not None:
            return best
    return None


def _found_wheels(urdf: Any, tree: _Tree, wheel_radius: float | None,
                  warn: list[str], repair: bool = False) -> list[FoundWheel]:
    links = {link.name: link for link in urdf.robot.links}
    joints = {joint.name: joint for joint in urdf.robot.joints}
    found = []
    for name, joint in joints.items():
        if tree.role.get(joint.child) != "wheel" or tree.owner.get(joint.child) != name:
            continue
        members = [links[link] for link, who in tree.owner.items()
                   if who == name and tree.role[link] == "wheel"]
        pose = tree.pose[joint.child]
        centre = pose[:3, 3]
        axis = pose[:3, :3] @ _axis(joint)
        if abs(axis[2]) > 1e-6:
            warn.append(f"joint {_safe(name)!r}: its axis is tilted "
                        f"{math.degrees(math.asin(min(1.0, abs(axis[2])))):.2g} deg out of the "
                        "ground plane (a rounded rpy?); its projection onto the plane is used")
        if joint.mimic is not None:
            warn.append(f"joint {_safe(name)!r} mimics joint {_safe(joint.mimic.joint)!r}: "
                        "wmrsim drives every wheel on its own (the mimic is ignored)")
        planar = np.array([axis[0], axis[1], 0.0])
        planar /= np.linalg.norm(planar)
        parts = [part for part in (link_part(link, tree.pose[link.name], [], repair)
                                   for link in members) if part is not None]
        inertia = spin_inertia(parts, centre, planar)
        for part in parts:
            moments = np.linalg.eigvalsh(part.inertia)
            about = float(planar @ part.inertia @ planar)
            if part.mass > 0 and moments[-1] > 0 and about < moments[-1] * (1 - 1e-3):
                warn.append(f"link {_safe(part.link)!r}: its moment about the wheel axis "
                            f"({about:.4g} kg m^2) is not its largest ({moments[-1]:.4g}); a "
                            "wheel spins about its largest (a disc: m r^2/2 against "
                            "m (3 r^2 + h^2)/12), so the tensor looks written for another "
                            "axis (used as written)")
        if wheel_radius is not None:
            radius, source = wheel_radius, "--wheel-radius"
        else:
            measured = _wheel_radius(members, tree, planar, warn)
            if measured is None:
                raise ConfigError("wheel_radius", MISSING, f"the radius of wheel "
                                  f"{_safe(joint.child)!r} (m): its geometry has no cylinder "
                                  "or sphere; give --wheel-radius")
            radius, source = measured
        found.append(FoundWheel(name, joint.child, centre, planar, radius, source, inertia,
                                float(sum(part.mass for part in parts))))
    return found


# ---------------------------------------------------------------- layouts


def _fmt(value: float) -> str:
    return f"{value:.6g}"


def _describe(wheels: Sequence[FoundWheel]) -> str:
    return "; ".join(f"{_safe(w.joint)} at ({_fmt(w.centre[0])}, {_fmt(w.centre[1])}) m, axis "
                     f"({_fmt(w.axis[0])}, {_fmt(w.axis[1])})" for w in wheels)


def _signs(wheels: Sequence[FoundWheel], layout: WheelLayout) -> tuple[int, ...]:
    """+1 where the joint's positive angle rolls the wheel along wmrsim's drive direction."""
    signs = []
    for found, wheel in zip(wheels, layout.wheels, strict=True):
        drive = np.array([math.cos(wheel.beta), math.sin(wheel.beta)])
        signs.append(1 if float(found.drive @ drive) > 0 else -1)
    return tuple(signs)


def _close(a: float, b: float, scale: float) -> bool:
    return abs(a - b) <= PLACE_TOLERANCE * max(scale, 1e-9)


def _order_corners(wheels: Sequence[FoundWheel], centre: np.ndarray) -> list[FoundWheel]:
    """FL, FR, RR, RL about ``centre`` (x forward, y left)."""
    def quadrant(w: FoundWheel) -> int:
        x, y = w.centre[:2] - centre
        return {(True, True): 0, (True, False): 1, (False, False): 2, (False, True): 3}[
            (x > 0, y > 0)]
    ordered = sorted(wheels, key=quadrant)
    if sorted(quadrant(w) for w in wheels) != [0, 1, 2, 3]:
        raise ConfigError("layout", Text(f"four wheels that are not one per corner "
                                         f"({_describe(wheels)})"),
                          "wheels at the corners of a rectangle about their centroid")
    return ordered


def _axle_pair(wheels: Sequence[FoundWheel], scale: float) -> bool:
    """True when two wheels share one axle along body y: same x, axes along +-y."""
    a, b = wheels
    return (_close(a.centre[0], b.centre[0], scale) and abs(a.axis[0]) < AXIS_TOLERANCE
            and abs(b.axis[0]) < AXIS_TOLERANCE)


def infer_layout(wheels: Sequence[FoundWheel], name: str | None, reference: str
                 ) -> tuple[str, dict[str, Any], list[FoundWheel], np.ndarray]:
    """The layout of the drive wheels: its name, its scenario keys, the wheels in its
    order and B (2,) in the base frame.

    Inferred when ``name`` is None: two coaxial wheels on an axle along body y
    are ``differential``, four in two such pairs at the corners of a rectangle
    ``skid-steer-4``. ``omni-3`` and ``mecanum-4`` must be named.
    """
    count = len(wheels)
    scale = max([float(np.max(np.abs(w.centre[:2]))) for w in wheels] + [1e-3])
    if count == 0:
        raise ConfigError("wheels", Text("no drive wheels (no continuous joint with a "
                                         "horizontal axis on the base or on a part of it)"),
                          "a robot whose wheels are continuous joints, or revolute ones named "
                          "with --wheel-joints; with --base-link the robot's base if the "
                          "URDF's root is not it")
    if count > MAX_WHEELS:
        raise ConfigError("wheels", Text(f"{count} drive wheels"), f"at most {MAX_WHEELS}")
    for i, first in enumerate(wheels):
        for second in wheels[i + 1:]:
            if np.linalg.norm(first.centre[:2] - second.centre[:2]) <= PLACE_TOLERANCE * scale:
                raise ConfigError("wheels", Text(f"joints {_safe(first.joint)!r} and "
                                                 f"{_safe(second.joint)!r} at the same place "
                                                 f"({_describe([first])})"),
                                  "drive wheels at distinct places in the ground plane")
    if name is None:
        if count == 2 and _axle_pair(wheels, scale):
            name = "differential"
        elif count == 4:
            centre = np.mean([w.centre[:2] for w in wheels], axis=0)
            try:
                ordered = _order_corners(wheels, centre)
            except ConfigError:
                ordered = []
            if ordered and _axle_pair([ordered[0], ordered[1]], scale) and \
                    _axle_pair([ordered[3], ordered[2]], scale):
                name = "skid-steer-4"
        if name is None:
            raise ConfigError("layout", Text(f"{count} drive wheels: {_describe(wheels)}"),
                              f"the layout named (--layout: one of {', '.join(PRESETS)}); only "
                              "two coaxial wheels (differential) or four in two coaxial pairs "
                              "(skid-steer-4) are recognised, rollers are not in a URDF")
    if name not in PRESETS:
        raise ConfigError("layout", name, f"one of {', '.join(PRESETS)}")
    needed = {"differential": 2, "skid-steer-4": 4, "omni-3": 3, "mecanum-4": 4}[name]
    if count != needed:
        raise ConfigError("layout", name, f"a layout of {count} wheels ({name} has {needed}): "
                          f"{_describe(wheels)}")
    holonomic = name in ("omni-3", "mecanum-4")
    if reference == "base-link" and not holonomic:
        raise ConfigError("reference", reference, f"axle: the {name} model puts B at the drive "
                          "axle's midpoint (base-link is for omni-3 and mecanum-4)")
    centre = np.mean([w.centre[:2] for w in wheels], axis=0)
    radii = np.array([w.radius for w in wheels])
    if name == "differential":
        if not _axle_pair(wheels, scale):
            raise ConfigError("layout", name, "two wheels on one axle along the base link's y "
                              f"axis (same x, axes along y): {_describe(wheels)}")
        ordered = sorted(wheels, key=lambda w: -w.centre[1])
        keys = {"half_track": 0.5 * abs(ordered[0].centre[1] - ordered[1].centre[1])}
    elif name == "omni-3":
        offsets = np.array([w.centre[:2] - centre for w in wheels])
        distances = np.linalg.norm(offsets, axis=1)
        angles = np.arctan2(offsets[:, 1], offsets[:, 0])
        first = int(np.argmin(np.abs(angles)))
        ordered = sorted(wheels, key=lambda w: (math.atan2(*(w.centre[:2] - centre)[::-1])
                                                - angles[first]) % (2 * math.pi))
        expected = [angles[first] + 2 * math.pi * k / 3 for k in range(3)]
        actual = [math.atan2(*(w.centre[:2] - centre)[::-1]) for w in ordered]
        if not (np.allclose(distances, distances[0], rtol=PLACE_TOLERANCE) and
                abs(angles[first]) < 1e-3 and
                all(abs(math.remainder(a - e, 2 * math.pi)) < 1e-3
                    for a, e in zip(actual, expected, strict=True))):
            raise ConfigError("layout", name, "three wheels at one distance from their centroid, "
                              f"120 deg apart, one straight ahead (+x): {_describe(wheels)}")
        keys = {"radius": float(distances[0])}
    else:
        ordered = _order_corners(wheels, centre)
        offsets = np.abs(np.array([w.centre[:2] - centre for w in ordered]))
        if not np.allclose(offsets, offsets[0], rtol=PLACE_TOLERANCE, atol=1e-9 * scale):
            raise ConfigError("layout", name, "four wheels at the corners (+-l, +-w) of a "
                              f"rectangle about their centroid: {_describe(wheels)}")
        keys = {"half_wheelbase": float(offsets[0][0]), "half_track": float(offsets[0][1])}
    origin = centre if reference == "axle" else np.zeros(2)  # the base link's origin
    keys["wheel_radius"] = float(np.mean(radii))
    keys = {key: float(value) for key, value in keys.items()}
    if not np.allclose(radii, radii[0], rtol=1e-6) or not np.allclose(origin, centre):
        return name, {"custom": True, **keys}, list(ordered), origin
    return name, keys, list(ordered), origin


def _layout_of(name: str, keys: dict[str, Any], ordered: Sequence[FoundWheel],
               origin: np.ndarray) -> tuple[WheelLayout, dict[str, Any]]:
    """The WheelLayout and its scenario block: the preset, or custom wheels where the
    URDF's radii differ or B is not the wheels' centroid."""
    inertias = [w.inertia for w in ordered]
    dimensions = {k: v for k, v in keys.items() if k != "custom"}
    try:
        layout = preset(name, wheel_inertia=inertias, **dimensions)
    except ConfigError as error:
        raise error.under("wheels") from None
    if "custom" not in keys:
        block = {"layout": name, **dimensions, "wheel_inertia": _inertia_value(inertias)}
        return layout, block
    centre = np.mean([w.centre[:2] for w in ordered], axis=0)
    shift = centre - origin
    wheels = []
    for wheel, found in zip(layout.wheels, ordered, strict=True):
        wheels.append(Wheel((wheel.position[0] + shift[0], wheel.position[1] + shift[1]),
                            wheel.beta, wheel.gamma, found.radius, wheel.kind, None, wheel.inertia))
    custom = WheelLayout(tuple(wheels), "custom")
    block = {"layout": "custom", "wheels": [
        {"position": [float(w.position[0]), float(w.position[1])], "beta": float(w.beta),
         "gamma": float(w.gamma), "radius": float(w.radius), "kind": w.kind,
         "inertia": float(w.inertia)} for w in wheels]}
    return custom, block


def _inertia_value(inertias: Sequence[float]) -> float | list[float]:
    return float(inertias[0]) if np.allclose(inertias, inertias[0], rtol=1e-12) else \
        [float(value) for value in inertias]


# ---------------------------------------------------------------- the import


def _footprint(urdf: Any, tree: _Tree, origin: np.ndarray) -> tuple[float, float] | None:
    """Length and width (m) of the box, cylinder and sphere geometry's extent in the plane,
    about B; None when there is none (meshes only)."""
    points = []
    for link in urdf.robot.links:
        if tree.role.get(link.name) in (None, "detached"):
            continue
        for shape in link.collisions or link.visuals:
            geometry = shape.geometry
            if geometry is None:
                continue
            frame = tree.pose[link.name] @ _matrix(shape.origin)
            if geometry.box is not None:
                half = 0.5 * np.asarray(geometry.box.size, float)
            elif geometry.cylinder is not None:
                c = geometry.cylinder
                half = np.array([c.radius, c.radius, 0.5 * c.length], float)
            elif geometry.sphere is not None:
                half = np.full(3, float(geometry.sphere.radius))
            else:
                continue
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1)
                                for sz in (-1, 1)]) * half
            points.append((corners @ frame[:3, :3].T + frame[:3, 3])[:, :2] - origin)
    if not points:
        return None
    extent = np.concatenate(points)
    length = 2 * float(np.max(np.abs(extent[:, 0])))
    width = 2 * float(np.max(np.abs(extent[:, 1])))
    return (length, width) if length > 0 and width > 0 and math.isfinite(length + width) \
        else None


def _default_base(urdf: Any, base_link: str | None) -> str:
    names = [link.name for link in urdf.robot.links]
    if base_link is not None:
        if base_link not in names:
            close = [n for n in names if "base" in n.lower()][:5] or names[:5]
            raise ConfigError("base_link", _safe(base_link), f"a link of this URDF, e.g. "
                              f"{', '.join(_safe(n) for n in close)}")
        return base_link
    if "base_link" in names:
        return "base_link"
    children = {joint.child for joint in urdf.robot.joints}
    roots = [name for name in names if name not in children]
    if len(roots) != 1:
        raise ConfigError("base_link", MISSING, f"the base link named (--base-link): the URDF "
                          f"has {len(roots)} root links ({', '.join(_safe(r) for r in roots[:5])})")
    below = [joint for joint in urdf.robot.joints if joint.parent == roots[0]]
    if len(below) == 1 and below[0].type in ("floating", "planar"):
        return below[0].child  # a world link: the robot starts below its free joint
    return roots[0]


def load(path: str | Path, *, base_link: str | None = None, reference: str = "axle",
         layout: str | None = None, wheel_radius: float | None = None,
         wheel_joints: Sequence[str] | None = None,
         xacro_args: Mapping[str, str] | None = None,
         repair_inertia: bool = False) -> UrdfImport:
    """Import a URDF robot: the merged planar body, its wheel layout and a scenario.

    Parameters
    ----------
    path : str or Path
        A ``.urdf`` file, or ``.xacro`` (expanded with the ``xacro`` package).
    base_link : str, optional
        The robot's base link (default: ``base_link`` if there is one, else the root).
    reference : {"axle", "base-link"}
        B at the drive axle's midpoint (the wheels' centroid for four), or at the base
        link's origin (holonomic layouts only).
    layout : str, optional
        ``differential``, ``skid-steer-4``, ``omni-3`` or ``mecanum-4``; inferred for the
        first two when not given.
    wheel_radius : float, optional
        m, for wheels whose geometry is a mesh (overrides the geometry's radius).
    wheel_joints : sequence of str, optional
        The drive wheels' continuous joints (default: every continuous joint on the
        base with a horizontal axis); the others are passive.
    xacro_args : mapping, optional
        ``name: value`` arguments of a xacro file.
    repair_inertia : bool
        Replace each inertia tensor no body can have (a negative principal moment, or
        moments that break the triangle inequality: often round-off in a tiny link's
        numbers) by the nearest valid one (:func:`nearest_inertia`), with a warning per
        link saying by how much; without it such a tensor is refused (negative) or used as
        written with a warning (the triangle inequality).

    Returns
    -------
    UrdfImport
        The robot, layout, scenario and provenance; each warning is also issued as a
        :class:`~wmrsim.errors.WmrsimWarning`.
    """
    if reference not in REFERENCES:
        raise ConfigError("reference", reference, f"one of {', '.join(REFERENCES)}")
    if layout is not None and layout not in PRESETS:
        raise ConfigError("layout", layout, f"one of {', '.join(PRESETS)}")
    if wheel_radius is not None:
        from wmrsim.physics.wheels import layout_length

        wheel_radius = layout_length("wheel_radius", wheel_radius)
    if not isinstance(repair_inertia, bool):
        raise ConfigError("repair_inertia", repair_inertia, "True or False")
    if wheel_joints is not None:
        if isinstance(wheel_joints, str) or not all(isinstance(j, str) for j in wheel_joints):
            raise ConfigError("wheel_joints", wheel_joints, "a list of joint names")
        wheel_joints = list(wheel_joints)
    urdf, warn = read_urdf(path, xacro_args)
    base = _default_base(urdf, base_link)
    joints = {joint.name: joint for joint in urdf.robot.joints}
    if wheel_joints is not None and len(set(wheel_joints)) != len(wheel_joints):
        raise ConfigError("wheel_joints", [_safe(j) for j in wheel_joints], "each joint once")
    for name in wheel_joints or []:
        if name not in joints or joints[name].type not in ("continuous", "revolute"):
            wheel_like = [_safe(j.name) for j in urdf.robot.joints
                          if j.type in ("continuous", "revolute")]
            raise ConfigError("wheel_joints", _safe(name), "continuous or revolute joints of "
                              f"this URDF: {', '.join(wheel_like[:10]) or 'it has none'}")
    tree = _walk(urdf, base, wheel_joints)
    links = {link.name: link for link in urdf.robot.links}
    apart = [name for name in links if name not in tree.pose and name not in tree.detached]
    if apart:
        warn.append(f"{len(apart)} links are not connected to {_safe(base)!r} and are left "
                    f"out: {', '.join(_safe(name) for name in apart[:10])}")
    parts = [part for name, kind in tree.role.items() if kind != "detached"
             for part in [link_part(links[name], tree.pose[name], warn, repair_inertia)]
             if part is not None]
    found = _found_wheels(urdf, tree, wheel_radius, warn, repair_inertia)
    if wheel_joints is not None:
        missing = [j for j in wheel_joints if j not in {w.joint for w in found}]
        if missing:
            raise ConfigError("wheel_joints", _safe(missing[0]), "a joint on the base (or on a "
                              "part of it) with a horizontal axis: a wheel, not a caster's "
                              "swivel")
    name, keys, ordered, origin = infer_layout(found, layout, reference)
    wheel_layout, block = _layout_of(name, keys, ordered, origin)
    mass, com3, inertia = merge_parts(parts)
    com = com3[:2] - origin
    footprint = _footprint(urdf, tree, origin)
    try:
        robot = Robot(mass=mass, inertia=inertia, com=(float(com[0]), float(com[1])),
                      **({} if footprint is None else {"footprint": footprint}))
    except ConfigError as error:
        raise error.under("robot") from None
    if inertia <= 0:
        raise ConfigError("robot.inertia", inertia, "a yaw inertia > 0 kg m^2: the links' "
                          "inertias and positions give none")
    notes = _notes(urdf, tree, parts, ordered, name, keys, origin, com3, reference, footprint)
    scenario = _scenario(urdf, robot, block, wheel_layout, Path(path))
    for text in warn:
        warnings.warn(text, WmrsimWarning, stacklevel=2)
    return UrdfImport(robot, wheel_layout, scenario, tuple(ordered),
                      _signs(ordered, wheel_layout), origin, notes, tuple(warn), str(path))


def _notes(urdf: Any, tree: _Tree, parts: Sequence[_Part], ordered: Sequence[FoundWheel],
           name: str, keys: dict[str, Any], origin: np.ndarray, com3: np.ndarray,
           reference: str, footprint: tuple[float, float] | None) -> dict[str, str]:
    """Where each number came from, by scenario key."""
    masses = ", ".join(f"{_safe(p.link)} {_fmt(p.mass)}" for p in parts[:12])
    more = f" and {len(parts) - 12} more" if len(parts) > 12 else ""
    b_text = ("the drive axle's midpoint" if name == "differential" else
              "the wheels' centroid") if reference == "axle" else "the base link's origin"
    notes = {
        "robot.mass": f"kg: the sum over {len(parts)} links ({masses}{more} kg), wheels included",
        "robot.inertia": "kg m^2, yaw about the centre of mass: each link's I_zz rotated into "
                         "the base frame plus m d^2 (parallel axis); only I_zz of the 3-D "
                         "tensor is kept (planar model)",
        "robot.com": f"m, from B ({b_text}, at ({_fmt(origin[0])}, {_fmt(origin[1])}) in the "
                     f"base link) in its axes; the centre of mass is {_fmt(com3[2])} m above "
                     "the base link's origin (not used: planar model)",
    }
    if footprint is not None:
        notes["robot.footprint"] = "m, length and width of the geometry's extent about B " \
                                   "(drawing only)"
    order = ", ".join(f"{k + 1} = {_safe(w.joint)}" for k, w in enumerate(ordered))
    notes["wheels.layout"] = f"wheel {order} (wmrsim's numbering)"
    for key in ("half_track", "half_wheelbase", "radius"):
        if key in keys:
            notes[f"wheels.{key}"] = "m, from the wheel joints' origins"
    notes["wheels.wheel_radius"] = "m, " + "; ".join(sorted({w.radius_source for w in ordered}))
    notes["wheels.wheel_inertia"] = "kg m^2, each wheel's links about its joint axis (the " \
                                    "drive train's spin inertia)"
    if tree.held:
        notes["held"] = "joints held at zero, their links merged into the body: " + ", ".join(
            _safe(j) for j in tree.held[:10])
    casters = sorted({tree.owner[link] for link, kind in tree.role.items() if kind == "caster"})
    if casters:
        notes["casters"] = "passive (mass and inertia in the body, no friction modelled): " + \
                           ", ".join(_safe(c) for c in casters[:10])
    if tree.detached:
        notes["detached"] = "beyond a floating or planar joint, not part of the robot: " + \
                            ", ".join(_safe(d) for d in tree.detached[:10])
    return notes


#: The placeholder input's mean forward acceleration from rest, m/s^2.
START_ACCELERATION = 0.2


def start_torques(robot: Robot, layout: WheelLayout) -> np.ndarray:
    """Wheel torques (N m) that accelerate the robot straight ahead from rest at
    :data:`START_ACCELERATION`: the wrench ``(D + H^T diag(J) H) [a, 0, 0]`` (the spinning
    wheels and a sideways centre of mass included), allocated to the wheels over the
    components they drive, plus a skid-steer's rolling resistance at its static loads."""
    from wmrsim.physics.drivetrain import drive_inertia
    from wmrsim.physics.dynamics import mass_matrix
    from wmrsim.physics.skid_steer import SkidFriction, check_skid_steer_layout, wheel_loads

    acceleration = np.array([START_ACCELERATION, 0.0, 0.0])
    needed = (mass_matrix(robot) + drive_inertia(layout)) @ acceleration
    h_t = layout.spin_matrix.T
    if layout.holonomic:
        return np.linalg.pinv(h_t) @ needed
    rows = [0, 2]  # F_x and M_z: the ground holds a standard wheel sideways
    torques = np.linalg.lstsq(h_t[rows], needed[rows], rcond=None)[0]
    try:
        check_skid_steer_layout(layout)
    except ConfigError:
        return torques
    rolling = SkidFriction().rolling * wheel_loads(robot, layout) * layout.radii
    return torques + rolling


#: How far the placeholder's turning moment exceeds what a skid-steer's tyres resist.
TURN_MARGIN = 1.5


def turn_torques(robot: Robot, layout: WheelLayout) -> np.ndarray:
    """Wheel torques (N m) of a yaw moment that turns the robot on the spot: for a
    skid-steer :data:`TURN_MARGIN` times the moment its skidding tyres resist,
    ``mu sum N_i |x_i|`` (each wheel's lateral friction ``mu N_i`` at its distance ``x_i``
    ahead of or behind B, at the static loads), allocated as :func:`start_torques`
    allocates; zero for other layouts, whose wheels roll sideways or whose yaw needs no
    more than the start's swing."""
    from wmrsim.physics.skid_steer import SkidFriction, check_skid_steer_layout, wheel_loads

    try:
        check_skid_steer_layout(layout)
    except ConfigError:
        return np.zeros(len(layout))
    x = np.array([wheel.position[0] for wheel in layout.wheels])
    moment = TURN_MARGIN * SkidFriction().mu * float(np.sum(wheel_loads(robot, layout)
                                                            * np.abs(x)))
    rows = [0, 2]
    return np.linalg.lstsq(layout.spin_matrix.T[rows], np.array([0.0, moment]),
                           rcond=None)[0]


def _scenario_name(name: str, path: Path) -> str:
    """A scenario name (letters, digits, ``.``, ``_``, ``-``, starting with a letter or a
    digit) from the robot's name, else the file's, else ``urdf-robot``."""
    for candidate in (name, path.stem):
        text = re.sub(r"[^A-Za-z0-9_.-]+", "-", _safe(candidate or "", 60)).strip("-._")
        if text and text[0].isalnum():
            return text
    return "urdf-robot"


def _scenario(urdf: Any, robot: Robot, block: dict[str, Any], layout: WheelLayout,
              path: Path) -> dict[str, Any]:
    """A runnable scenario: the robot, its wheels, and wheel torques that excite it —
    :func:`start_torques` on average, each wheel's swinging at its own frequency (by twice
    that, and a skid-steer's by :func:`turn_torques` more, enough to skid its tyres), so
    the robot speeds up, slows down and turns both ways (a log of it identifies the robot).
    Checked as a scenario file is; its step halved while the model warns that it is too
    large for the tyres or the friction."""
    from dataclasses import replace as replaced

    from wmrsim.io.scenario import prepare_run

    torques, turning = start_torques(robot, layout), np.abs(turn_torques(robot, layout))
    count = len(torques)
    scenario = {
        "name": _scenario_name(urdf.robot.name, path),
        "description": f"imported from {_safe(path.name)} by wmrsim import-urdf",
        "robot": {"mass": robot.mass, "inertia": robot.inertia, "com": list(robot.com),
                  "footprint": list(robot.footprint)},
        "wheels": block,
        "input": {"wheel_torques": {
            "type": "sine", "offset": [float(f"{t:.6g}") for t in torques],
            "amplitude": [float(f"{(max(2.0 * abs(t), 1e-3) + turn) * (1.0 - 0.3 * (k % 2)):.6g}")
                          for k, (t, turn) in enumerate(zip(torques, turning, strict=True))],
            "omega": [round(1.1 + 0.6 * k, 3) for k in range(count)],
            "phase": [float(k) for k in range(count)]}},
        "simulation": {"duration": 10.0, "dt": 0.005, "method": "rk4", "output_dt": 0.01},
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            _, run = prepare_run(scenario)
        except ConfigError as error:
            raise ConfigError(error.path, error.value, f"{error.expected} (in the scenario "
                              "this URDF gives: check its numbers)") from None
        options = run.options
        while run.model.stability_notes(options) and options.dt > 1e-4:
            options = replaced(options, dt=options.dt / 2)
    scenario["simulation"]["dt"] = options.dt
    return scenario


# ---------------------------------------------------------------- YAML text


def _yaml_value(value: Any) -> str:
    """``value`` as YAML flow text: floats always with a point (YAML 1.1 reads ``1e-05``
    as text), strings as JSON (escaped), lists and mappings in brackets."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, float):
        text = repr(value)
        if "e" in text and "." not in text.split("e")[0]:
            mantissa, exponent = text.split("e")
            text = f"{mantissa}.0e{exponent}"
        return text
    if isinstance(value, int):
        return str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_yaml_value(item) for item in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{key}: {_yaml_value(item)}" for key, item in value.items()) + "}"
    return json.dumps(str(value), ensure_ascii=True)


#: The words of an imported scenario's first line by which import-urdf knows its own files.
IMPORT_MARK = b" import-urdf of "


def write_scenario(path: str | Path, text: str) -> Path:
    """Write an imported scenario's ``text`` (:func:`scenario_yaml`) to ``path``, atomically:
    a new ``.yaml`` file or one import-urdf wrote before (its first line), never another
    file, a URDF or a path inside a wmrsim output folder
    (:func:`~wmrsim.io.formats.owned_target`)."""
    from wmrsim.io.formats import atomic_write, has_mark, owned_target

    target = owned_target(path, "--out", "scenario file",
                          lambda found: has_mark(found, IMPORT_MARK, size=512),
                          suffixes=(".yaml", ".yml"))
    with atomic_write(target) as stream:
        stream.write(text)
    return target


def scenario_yaml(imported: UrdfImport) -> str:
    """The imported scenario as YAML, with the provenance of each number as comments."""
    from wmrsim._version import version

    scenario, notes = imported.scenario, imported.notes
    lines = [f"# wmrsim {version()} import-urdf of {_safe(Path(imported.source).name)}",
             "# Planar model: only the yaw inertia of the merged 3-D body is kept.",
             *(f"# {_safe(notes[key], 400)}" for key in ("held", "casters", "detached")
               if key in notes),
             *(f"# warning: {_safe(text, 400)}" for text in imported.warnings[:MAX_LISTED]),
             *([f"# ... and {len(imported.warnings) - MAX_LISTED} more warnings"]
               if len(imported.warnings) > MAX_LISTED else [])]
    for section, value in scenario.items():
        if not isinstance(value, dict):
            lines.append(f"{section}: {_yaml_value(value)}")
            continue
        lines.append(f"{section}:")
        for key, item in value.items():
            note = notes.get(f"{section}.{key}")
            if note:
                lines.append(f"  # {_safe(note, 400)}")
            if key == "wheels" and isinstance(item, list):
                lines.append("  wheels:")
                lines += [f"    - {_yaml_value(wheel)}" for wheel in item]
                continue
            if section == "input":
                lines.append(f"  # N m, a placeholder that excites the robot: the offsets "
                             f"start it straight ahead at {START_ACCELERATION:g} m/s^2, each "
                             "wheel's torque swings at its own rate (rad/s), so it turns both "
                             "ways; replace with your own input")
            lines.append(f"  {key}: {_yaml_value(item)}")
    signs = [f"wheel {k + 1} turns against joint {_safe(w.joint)!r}'s positive angle"
             for k, (w, s) in enumerate(zip(imported.wheels, imported.joint_signs, strict=True))
             if s < 0]
    if signs:
        lines.insert(2, "# " + "; ".join(signs) + " (wmrsim's positive spin rolls forward)")
    return "\n".join(lines) + "\n"
