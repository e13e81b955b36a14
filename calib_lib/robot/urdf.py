"""A serial chain of a URDF file as a standard DH robot (``axes_dh``).

Reads revolute, continuous and fixed joints: ``<origin xyz rpy>`` (m, rad;
rotation Rz(yaw) Ry(pitch) Rx(roll)), ``<axis xyz>`` (default 1 0 0, in the
joint frame) and ``<limit lower upper>`` (rad, kept as the robot's joint
limits; a continuous joint is unlimited). The chain runs from ``base_link``
(default: the root link) down to ``tip_link`` (default: the one leaf below the
base, when there is one). The tip link's origin becomes the flange; fixed
joints are folded into the transforms. Prismatic, floating, planar and mimic
joints are refused: the workbook models revolute chains.

The file is parsed with ``xml.etree.ElementTree`` after refusing any DOCTYPE
or entity declaration (no entity expansion can happen) and is at most
``reading.MAX_CONFIG_BYTES``. Every problem is a one-line DatasetError naming
the file.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from calib_lib.errors import DatasetError
from calib_lib.files import name_problem
from calib_lib.reading import MAX_CONFIG_BYTES, read_bytes
from calib_lib.robot.axes_dh import dh_from_axes
from calib_lib.robot.model import Robot, value_problem

MOVABLE = ("revolute", "continuous")
_REFUSED = {
    "prismatic": "is prismatic; the workbook models revolute joints only",
    "floating": "is floating; a serial chain has revolute and fixed joints only",
    "planar": "is planar; a serial chain has revolute and fixed joints only",
}
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's fixed-axis rotation Rz(yaw) Ry(pitch) Rx(roll), (3, 3)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _numbers(path, text, count: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in (text or "").split()]
    except ValueError:
        raise DatasetError(path, f"{what}: {text!r} is not {count} numbers") from None
    if len(values) != count or not all(math.isfinite(v) for v in values):
        raise DatasetError(path, f"{what}: {text!r} is not {count} finite numbers")
    return values


def _parse(path: Path) -> ET.Element:
    data = read_bytes(path, "URDF file", MAX_CONFIG_BYTES)
    if _DECLARATION.search(data):
        raise DatasetError(path, "DOCTYPE or ENTITY declarations are not allowed in a URDF file")
    try:
        root = ET.fromstring(data)
    except ET.ParseError as err:
        raise DatasetError(path, f"not well-formed XML ({err})") from None
    if root.tag != "robot":
        raise DatasetError(path, f"expected a <robot> element, found <{root.tag}>")
    return root


def _joints(path: Path, root: ET.Element) -> tuple[set, dict]:
    """(link names, child link -> joint element)."""
    links = set()
    for link in root.findall("link"):
        name = link.get("name")
        if not name or name in links:
            raise DatasetError(path, f"a <link> without a name or named twice ({name!r})")
        links.add(name)
    by_child, names = {}, set()
    for joint in root.findall("joint"):
        name = joint.get("name")
        if not name or name in names:
            raise DatasetError(path, f"a <joint> without a name or named twice ({name!r})")
        names.add(name)
        ends = [joint.find(tag) for tag in ("parent", "child")]
        if any(end is None or end.get("link") not in links for end in ends):
            raise DatasetError(
                path, f"joint {name!r}: parent and child must name links of the file"
            )
        child = ends[1].get("link")
        if child in by_child:
            raise DatasetError(path, f"link {child!r} is the child of two joints")
        by_child[child] = joint
    return links, by_child


def _chain(path, links, by_child, base_link, tip_link) -> tuple[list[ET.Element], str, str]:
    """(the joints from base_link down to tip_link in order, base_link, tip_link)."""
    roots = sorted(links - set(by_child))
    if base_link is None:
        if len(roots) != 1:
            raise DatasetError(path, f"expected one root link, found {roots}; give base_link")
        base_link = roots[0]
    for label, link in (("base link", base_link), ("tip link", tip_link)):
        if link is not None and link not in links:
            raise DatasetError(path, f"{label} {link!r} is not a link of the file")
    if tip_link is None:
        below = _descendants(base_link, by_child)
        parents = {by_child[c].find("parent").get("link") for c in below}
        leaves = sorted(below - parents)
        if len(leaves) != 1:
            raise DatasetError(
                path,
                f"the chain below {base_link!r} branches into leaves {leaves}; give tip_link",
            )
        tip_link = leaves[0]
    chain, link = [], tip_link
    while link != base_link:
        if link not in by_child:
            raise DatasetError(path, f"tip link {tip_link!r} is not below base link {base_link!r}")
        chain.append(by_child[link])
        link = by_child[link].find("parent").get("link")
    return chain[::-1], base_link, tip_link


def _descendants(link: str, by_child: dict) -> set:
    children: dict[str, list[str]] = {}
    for child, joint in by_child.items():
        children.setdefault(joint.find("parent").get("link"), []).append(child)
    found, stack = set(), [link]
    while stack:
        for child in children.get(stack.pop(), []):
            found.add(child)
            stack.append(child)
    return found


def _joint_frame(path, joint) -> tuple[np.ndarray, np.ndarray, tuple[float, float] | None]:
    """(origin transform (4, 4), unit axis in the joint frame, limits or None) of a joint."""
    name, kind = joint.get("name"), joint.get("type")
    if kind in _REFUSED:
        raise DatasetError(path, f"joint {name!r} {_REFUSED[kind]}")
    if kind not in (*MOVABLE, "fixed"):
        raise DatasetError(path, f"joint {name!r}: unknown joint type {kind!r}")
    if joint.find("mimic") is not None:
        raise DatasetError(path, f"joint {name!r} mimics another; every joint must move alone")
    origin = joint.find("origin")
    origin = {} if origin is None else origin.attrib
    transform = np.eye(4)
    transform[:3, 3] = _numbers(path, origin.get("xyz", "0 0 0"), 3, f"joint {name!r} origin xyz")
    rpy = _numbers(path, origin.get("rpy", "0 0 0"), 3, f"joint {name!r} origin rpy")
    transform[:3, :3] = rpy_matrix(*rpy)
    axis_element = joint.find("axis")
    axis_text = "1 0 0" if axis_element is None else axis_element.get("xyz", "1 0 0")
    axis = np.array(_numbers(path, axis_text, 3, f"joint {name!r} axis"))
    if kind != "fixed" and np.linalg.norm(axis) < 1e-9:
        raise DatasetError(path, f"joint {name!r}: axis {axis_text!r} has no direction")
    limits = None
    if kind == "revolute":
        element = joint.find("limit")
        if element is None:
            raise DatasetError(path, f"joint {name!r}: a revolute joint needs <limit lower upper>")
        lo, hi = (
            _numbers(path, element.get(k, "0"), 1, f"joint {name!r} limit {k}")[0]
            for k in ("lower", "upper")
        )
        if not lo < hi:
            raise DatasetError(path, f"joint {name!r}: limit lower {lo} must lie below upper {hi}")
        limits = (lo, hi)
    elif kind == "continuous":
        limits = (-math.inf, math.inf)
    return transform, axis / max(np.linalg.norm(axis), 1e-300), limits


def load_urdf(
    path: str | Path,
    base_link: str | None = None,
    tip_link: str | None = None,
    name: str | None = None,
) -> Robot:
    """The chain base_link -> tip_link of a URDF file as a Robot (tool point at the tip)."""
    path = Path(path)
    root = _parse(path)
    links, by_child = _joints(path, root)
    chain, base_link, tip_link = _chain(path, links, by_child, base_link, tip_link)
    frame, points, directions, names, limits = np.eye(4), [], [], [], []
    for joint in chain:
        origin, axis, joint_limits = _joint_frame(path, joint)
        frame = frame @ origin
        if joint.get("type") in MOVABLE:
            points.append(frame[:3, 3].copy())
            directions.append(frame[:3, :3] @ axis)
            names.append(joint.get("name"))
            limits.append(joint_limits)
    if not names:
        raise DatasetError(path, f"no revolute joint between {base_link!r} and {tip_link!r}")
    dh = dh_from_axes(points, directions, frame)
    for key in ("d", "a"):
        for i, value in enumerate(dh[key], start=1):
            problem = value_problem(key, value)
            if problem:
                raise DatasetError(path, f"DH {key}{i} of the chain: {problem}")
    label = name or root.get("name") or path.stem
    if name_problem(label):
        label = path.stem
    note = "" if dh["tip_oriented"] else "; flange frame = DH frame n (not the tip's orientation)"
    return Robot(
        label,
        dh["d"],
        dh["a"],
        dh["alpha"],
        dh["theta_offset"],
        tuple(names),
        source=f"URDF {path.name}, chain {base_link} -> {tip_link}{note}",
        file=path,
        base=dh["base"],
        joint_limits=tuple(limits),
    )
