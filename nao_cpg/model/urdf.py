"""Generate ``urdf/nao.urdf`` from the facts table.

    python -m nao_cpg.model.urdf            # (re)write urdf/nao.urdf
    python -m nao_cpg.model.urdf --check    # exit 1 if the committed file is stale

Choices made here (not facts; see urdf/README.md):
- ``torso`` is the root link and carries its published mass, so pybullet never adds its 1 kg default.
- Collision shapes are boxes and one sphere; the feet are boxes of the published sole size whose
  bottom face is the sole plane. Visual shapes are the same primitives, coloured.
- Frames (soles, FSRs, cameras, IMU, ...) are fixed links with a tiny inertial so that a loader that
  does not merge fixed links does not give them 1 kg; the grippers (children of LHand/RHand) likewise.
- ``base_link`` is the root, as in naoqi_driver's NAO URDF, with ``torso`` fixed under it at identity,
  so that TF's odom -> base_footprint -> base_link gives base_link one parent. The sim merges fixed
  links, and the order of a merge shows in the last bits of every step; so that the body pybullet
  moves is bit for bit the one before, base_link (not torso) carries the torso's mass and shapes:
  the two frames are one. ``base_footprint`` (REP 120: on the ground below the torso) is not a
  link: it moves against the torso with every step, so sim_node and the recorder put it on TF.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from xml.sax.saxutils import quoteattr

from nao_cpg import model

DEFAULT_OUTPUT = Path(__file__).resolve().parents[2] / "urdf" / "nao.urdf"

FRAME_MASS = 1e-6
#: the URDF's root link: the torso's body under naoqi_driver's name for it (see the module doc)
ROOT_LINK = "base_link"
FRAME_INERTIA = 1e-10
# The hand actuator (LHand/RHand) needs a body that pybullet can move: 1 g of the published hand mass
# (the finger mass, which the doc books on l_wrist/r_wrist) is moved to the gripper link.
GRIPPER_MASS = 1e-3
GRIPPER_INERTIA = 1e-8
_GRIPPERS = {"l_gripper": "l_wrist", "r_gripper": "r_wrist"}

# link -> list of (shape, size, xyz); box size = full extents (m), sphere size = (radius,)
_SHAPES: dict[str, list[tuple[str, tuple[float, ...], tuple[float, float, float]]]] = {
    "torso": [("box", (0.085, 0.13, 0.16), (-0.01, 0.0, 0.045))],
    "Head": [("sphere", (0.058,), (0.0, 0.0, 0.055))],
    "LBicep": [("box", (0.09, 0.05, 0.05), (0.05, 0.0, 0.0))],
    "RBicep": [("box", (0.09, 0.05, 0.05), (0.05, 0.0, 0.0))],
    "LForeArm": [("box", (0.06, 0.045, 0.045), (0.03, 0.0, 0.0))],
    "RForeArm": [("box", (0.06, 0.045, 0.045), (0.03, 0.0, 0.0))],
    "l_wrist": [("box", (0.07, 0.035, 0.045), (0.04, 0.0, -0.005))],
    "r_wrist": [("box", (0.07, 0.035, 0.045), (0.04, 0.0, -0.005))],
    "LThigh": [("box", (0.06, 0.06, 0.07), (0.0, 0.0, -0.05))],
    "RThigh": [("box", (0.06, 0.06, 0.07), (0.0, 0.0, -0.05))],
    "LTibia": [("box", (0.05, 0.05, 0.07), (0.0, 0.0, -0.05))],
    "RTibia": [("box", (0.05, 0.05, 0.07), (0.0, 0.0, -0.05))],
}
FOOT_THICKNESS = 0.03
# Visual-only shapes for links that need no collision shape (for pictures).
_VISUAL_ONLY: dict[str, list[tuple[str, tuple[float, ...], tuple[float, float, float]]]] = {
    "Neck": [("box", (0.03, 0.03, 0.04), (0.0, 0.0, -0.02))],
    "LShoulder": [("box", (0.04, 0.04, 0.04), (0.0, -0.01, 0.0))],
    "RShoulder": [("box", (0.04, 0.04, 0.04), (0.0, 0.01, 0.0))],
    "LHip": [("box", (0.05, 0.05, 0.04), (-0.01, 0.0, -0.01))],
    "RHip": [("box", (0.05, 0.05, 0.04), (-0.01, 0.0, -0.01))],
}
_COLOURS = {"white": (0.92, 0.92, 0.9, 1.0), "grey": (0.45, 0.47, 0.5, 1.0), "blue": (0.2, 0.45, 0.8, 1.0)}
_LINK_COLOUR = {ROOT_LINK: "white", "Head": "white", "l_ankle": "blue", "r_ankle": "blue",
                "LThigh": "white", "RThigh": "white", "LTibia": "white", "RTibia": "white"}
#: Links between which self-collision is kept (the legs can hit each other while walking).
SELF_COLLISION_LINKS = ("LTibia", "l_ankle", "RTibia", "r_ankle")


def _foot_shape(side: str) -> tuple[str, tuple[float, ...], tuple[float, float, float]]:
    s = model.sole(side)
    size = (s["x_max"] - s["x_min"], s["y_max"] - s["y_min"], FOOT_THICKNESS)
    xyz = ((s["x_max"] + s["x_min"]) / 2, (s["y_max"] + s["y_min"]) / 2, model.sole_z() + FOOT_THICKNESS / 2)
    return ("box", size, xyz)


def shapes(link: str) -> list[tuple[str, tuple[float, ...], tuple[float, float, float]]]:
    """Collision shapes of ``link`` in its frame."""
    if link == "l_ankle":
        return [_foot_shape("left")]
    if link == "r_ankle":
        return [_foot_shape("right")]
    return list(_SHAPES.get(link, []))


def _f(x: float) -> str:
    return repr(round(float(x), 9))


def _v(xs) -> str:
    return " ".join(_f(x) for x in xs)


def _geometry(shape: str, size: tuple[float, ...]) -> str:
    if shape == "box":
        return f'<box size="{_v(size)}"/>'
    return f'<sphere radius="{_f(size[0])}"/>'


def _link_xml(name: str, mass: float, com, inertia, collide, visual_only) -> list[str]:
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    out = [f"  <link name={quoteattr(name)}>",
           "    <inertial>",
           f'      <origin xyz="{_v(com)}" rpy="0 0 0"/>',
           f'      <mass value="{_f(mass)}"/>',
           f'      <inertia ixx="{_f(ixx)}" ixy="{_f(ixy)}" ixz="{_f(ixz)}" '
           f'iyy="{_f(iyy)}" iyz="{_f(iyz)}" izz="{_f(izz)}"/>',
           "    </inertial>"]
    colour = _LINK_COLOUR.get(name, "grey")
    for shape, size, xyz in collide + visual_only:
        out += ["    <visual>", f'      <origin xyz="{_v(xyz)}" rpy="0 0 0"/>',
                f"      <geometry>{_geometry(shape, size)}</geometry>",
                f'      <material name="{colour}"/>', "    </visual>"]
    for shape, size, xyz in collide:
        out += ["    <collision>", f'      <origin xyz="{_v(xyz)}" rpy="0 0 0"/>',
                f"      <geometry>{_geometry(shape, size)}</geometry>", "    </collision>"]
    out.append("  </link>")
    return out


def _frame_link(name: str) -> list[str]:
    i = FRAME_INERTIA
    return _link_xml(name, FRAME_MASS, (0, 0, 0), (i, 0, 0, i, 0, i), [], [])


def _parent(link: str) -> str:
    """The URDF link a facts-table child of ``link`` hangs from (the torso's body is ROOT_LINK)."""
    return ROOT_LINK if link == "torso" else link


def _fixed_joint(name: str, parent: str, child: str, xyz, rpy) -> list[str]:
    return [f'  <joint name={quoteattr(name)} type="fixed">',
            f"    <parent link={quoteattr(parent)}/>", f"    <child link={quoteattr(child)}/>",
            f'    <origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>', "  </joint>"]


def generate() -> str:
    """The URDF text (deterministic: same facts, same bytes)."""
    f = model.facts()
    out = ['<?xml version="1.0"?>',
           "<!-- GENERATED by `python -m nao_cpg.model.urdf` from nao_cpg/model/nao_h25_v4.yaml."
           " Do not edit by hand. -->",
           '<robot name="NaoH25V40">']
    for cname, rgba in _COLOURS.items():
        out.append(f'  <material name="{cname}"><color rgba="{_v(rgba)}"/></material>')
    for link in model.links():
        mass = link.mass - (GRIPPER_MASS if link.name in _GRIPPERS.values() else 0.0)
        out += _link_xml(_parent(link.name), mass, link.com, link.inertia, shapes(link.name),
                         _VISUAL_ONLY.get(link.name, []))
    joint_children = {j.child for j in model.joints()}
    for j in model.joints():
        if j.child in _GRIPPERS:
            g = GRIPPER_INERTIA
            out += _link_xml(j.child, GRIPPER_MASS, (0, 0, 0), (g, 0, 0, g, 0, g), [], [])
        out += [f'  <joint name={quoteattr(j.name)} type="revolute">',
                f"    <parent link={quoteattr(_parent(j.parent))}/>", f"    <child link={quoteattr(j.child)}/>",
                f'    <origin xyz="{_v(j.origin_xyz)}" rpy="0 0 0"/>',
                f'    <axis xyz="{_v(j.axis)}"/>',
                f'    <limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.max_effort)}"'
                f' velocity="{_f(j.max_velocity)}"/>']
        if j.mimic:
            out.append(f'    <mimic joint={quoteattr(j.mimic)} multiplier="1" offset="0"/>')
        out.append("  </joint>")
    frames = [("torso", ROOT_LINK, (0, 0, 0), (0, 0, 0))]
    frames += [(n, _parent(fr["parent"]), fr["xyz"], fr["rpy"]) for n, fr in f["frames"].items()
               if n not in joint_children]
    frames += [(f"{n}_frame", _parent(s["parent"]), s["xyz"], (0, 0, 0)) for n, s in model.fsr_sensors().items()]
    for name, parent, xyz, rpy in frames:
        out += _frame_link(name)
        out += _fixed_joint(f"{name}_fixedjoint", parent, name, xyz, rpy)
    out.append("</robot>")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--output", type=Path, default=DEFAULT_OUTPUT)
    ap.add_argument("--check", action="store_true", help="exit 1 if OUTPUT differs from the generated text")
    args = ap.parse_args(argv)
    text = generate()
    if args.check:
        current = args.output.read_text(encoding="utf-8") if args.output.exists() else ""
        if current != text:
            print(f"{args.output} is stale: run `python -m nao_cpg.model.urdf`", file=sys.stderr)
            return 1
        print(f"{args.output} is up to date")
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
