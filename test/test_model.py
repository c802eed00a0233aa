"""Unit tests of nao_cpg.model and the committed urdf/nao.urdf (pure: no rclpy)."""
from __future__ import annotations

import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pybullet as p
import pytest

from nao_cpg import model
from nao_cpg.model import urdf

REPO = Path(__file__).resolve().parents[1]
URDF_FILE = REPO / "urdf" / "nao.urdf"

#: NAOqi's joint names in ALMotion's "Body" order (docs/contract.md), written out independently of the facts.
NAOQI_BODY = (
    "HeadYaw", "HeadPitch", "LShoulderPitch", "LShoulderRoll", "LElbowYaw", "LElbowRoll", "LWristYaw",
    "LHand", "LHipYawPitch", "LHipRoll", "LHipPitch", "LKneePitch", "LAnklePitch", "LAnkleRoll",
    "RHipYawPitch", "RHipRoll", "RHipPitch", "RKneePitch", "RAnklePitch", "RAnkleRoll", "RShoulderPitch",
    "RShoulderRoll", "RElbowYaw", "RElbowRoll", "RWristYaw", "RHand",
)
#: Link and frame names of ros-naoqi's nao_description (naoV40 URDF) that tools look up by name.
ROS_NAOQI_NAMES = (
    "torso", "base_link", "Neck", "Head", "gaze", "LShoulder", "LBicep", "LElbow", "LForeArm", "l_wrist",
    "l_gripper", "RShoulder", "RBicep", "RElbow", "RForeArm", "r_wrist", "r_gripper", "LPelvis", "LHip",
    "LThigh", "LTibia", "LAnklePitch", "l_ankle", "l_sole", "RPelvis", "RHip", "RThigh", "RTibia",
    "RAnklePitch", "r_ankle", "r_sole", "CameraTop_frame", "CameraBottom_frame", "CameraTop_optical_frame",
    "ImuTorsoAccelerometer_frame", "ImuTorsoGyrometer_frame",
    "LFsrFL_frame", "LFsrFR_frame", "LFsrRL_frame", "LFsrRR_frame",
    "RFsrFL_frame", "RFsrFR_frame", "RFsrRL_frame", "RFsrRR_frame",
)
PUBLISHED_WHOLE_MASS_KG = 5.195  # Aldebaran V4 masses page, "Whole robot"
PUBLISHED_SOLE_XY_M = (0.157, 0.088)  # ALMotion foot bounding box (control-walk.html)
PUBLISHED_FOOT_HEIGHT_M = 0.04519  # V4 links page, FootHeight


@pytest.fixture(scope="module")
def tree() -> ET.Element:
    return ET.parse(URDF_FILE).getroot()


@pytest.fixture(scope="module")
def revolute(tree) -> list[ET.Element]:
    return [j for j in tree.findall("joint") if j.get("type") == "revolute"]


def _xyz(element: ET.Element, attr: str = "xyz") -> tuple[float, ...]:
    return tuple(float(v) for v in element.get(attr).split())


def _mass(link: ET.Element) -> float:
    return float(link.find("inertial/mass").get("value"))


# ---------------------------------------------------------------- the committed file is not stale
def test_committed_urdf_equals_generated():
    assert URDF_FILE.read_text(encoding="utf-8") == urdf.generate(), \
        "urdf/nao.urdf is stale: run `python -m nao_cpg.model.urdf`"


def test_urdf_check_command_exits_0():
    done = subprocess.run([sys.executable, "-m", "nao_cpg.model.urdf", "--check"], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr


def test_urdf_check_command_detects_stale_file(tmp_path):
    stale = tmp_path / "nao.urdf"
    stale.write_text(urdf.generate().replace('velocity="8.26797"', 'velocity="9.0"'), encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "nao_cpg.model.urdf", "--check", "--output", str(stale)],
                          cwd=REPO, capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert "stale" in done.stderr


# ---------------------------------------------------------------- joints
def test_26_revolute_joints_with_naoqi_names_in_body_order(revolute):
    assert tuple(j.get("name") for j in revolute) == NAOQI_BODY
    assert model.joint_names() == NAOQI_BODY


def test_only_fixed_joints_besides_the_revolute_ones(tree):
    assert {j.get("type") for j in tree.findall("joint")} == {"revolute", "fixed"}


@pytest.mark.parametrize("name", NAOQI_BODY)
def test_urdf_limits_equal_facts(revolute, name):
    facts = model.facts()["joints"][name]
    limit = next(j for j in revolute if j.get("name") == name).find("limit")
    for urdf_attr, fact_key in (("lower", "lower"), ("upper", "upper"), ("velocity", "max_velocity"),
                                ("effort", "max_effort")):
        assert float(limit.get(urdf_attr)) == pytest.approx(facts[fact_key], abs=1e-9), urdf_attr
    assert facts["lower"] < facts["upper"]
    assert facts["max_velocity"] > 0 and facts["max_effort"] > 0


def test_rhipyawpitch_mimics_lhipyawpitch(revolute):
    by_name = {j.get("name"): j for j in revolute}
    mimic = by_name["RHipYawPitch"].find("mimic")
    assert mimic is not None and mimic.get("joint") == "LHipYawPitch"
    assert float(mimic.get("multiplier")) == 1.0 and float(mimic.get("offset")) == 0.0
    assert [n for n, j in by_name.items() if j.find("mimic") is not None] == ["RHipYawPitch"]
    assert model.joint("RHipYawPitch").mimic == "LHipYawPitch"


def test_unknown_joint_name_raises_keyerror_naming_it():
    with pytest.raises(KeyError, match="LFoot"):
        model.joint("LFoot")


# ---------------------------------------------------------------- links, masses
def test_base_link_is_the_root_link_and_torso_is_fixed_to_it_at_identity(tree):
    """naoqi_driver's NAO URDF puts base_link at the root, so TF's odom -> base_footprint -> base_link
    gives it one parent; the torso's body sits on base_link (see nao_cpg.model.urdf)."""
    links = {link.get("name") for link in tree.findall("link")}
    children = {j.find("child").get("link") for j in tree.findall("joint")}
    assert links - children == {"base_link"} and "base_footprint" not in links
    (torso,) = [j for j in tree.findall("joint") if j.find("child").get("link") == "torso"]
    assert torso.get("type") == "fixed" and torso.find("parent").get("link") == "base_link"
    origin = torso.find("origin")
    assert [float(v) for v in origin.get("xyz").split() + origin.get("rpy").split()] == [0.0] * 6


@pytest.mark.parametrize("name", ROS_NAOQI_NAMES)
def test_ros_naoqi_link_and_frame_names_exist(tree, name):
    assert name in {link.get("name") for link in tree.findall("link")}


def test_facts_link_masses_sum_to_published_whole_robot_mass():
    assert len(model.links()) == 25
    assert model.total_mass() == pytest.approx(PUBLISHED_WHOLE_MASS_KG, abs=1e-3)
    assert model.facts()["total_mass"]["value"] == pytest.approx(model.total_mass(), abs=1e-6)


def test_urdf_masses_carry_the_facts(tree):
    """Every mass-carrying link has its published mass (the wrists lend 1 g to their gripper),
    every other link (frames) is next to massless, and no link lacks an <inertial> (1 kg in pybullet)."""
    masses = {link.get("name"): _mass(link) for link in tree.findall("link")}
    masses["torso"], masses["base_link"] = masses["base_link"], masses["torso"]  # the torso's body is base_link
    facts = {link.name: link.mass for link in model.links()}
    for name, mass in facts.items():
        gripper = {"l_wrist": "l_gripper", "r_wrist": "r_gripper"}.get(name)
        carried = masses[name] + (masses[gripper] if gripper else 0.0)
        assert carried == pytest.approx(mass, abs=1e-9), name
    assert sum(masses[n] for n in facts) == pytest.approx(PUBLISHED_WHOLE_MASS_KG, abs=3e-3)
    assert all(m <= 1e-3 for n, m in masses.items() if n not in facts)
    assert sum(masses.values()) == pytest.approx(PUBLISHED_WHOLE_MASS_KG, abs=1e-3)


@pytest.mark.parametrize("merge_fixed_links", [False, True], ids=["plain", "merged"])
def test_pybullet_total_mass_matches(merge_fixed_links):
    client = p.connect(p.DIRECT)
    try:
        flags = p.URDF_USE_INERTIA_FROM_FILE | (p.URDF_MERGE_FIXED_LINKS if merge_fixed_links else 0)
        body = p.loadURDF(str(URDF_FILE), flags=flags, physicsClientId=client)
        n = p.getNumJoints(body, physicsClientId=client)
        total = sum(p.getDynamicsInfo(body, i, physicsClientId=client)[0] for i in range(-1, n))
        revolute = [p.getJointInfo(body, i, physicsClientId=client)[1].decode() for i in range(n)
                    if p.getJointInfo(body, i, physicsClientId=client)[2] == p.JOINT_REVOLUTE]
    finally:
        p.disconnect(client)
    assert total == pytest.approx(model.total_mass(), abs=1e-3)
    assert total == pytest.approx(PUBLISHED_WHOLE_MASS_KG, abs=1e-3)
    assert tuple(revolute) == NAOQI_BODY


# ---------------------------------------------------------------- feet
@pytest.mark.parametrize("foot, sole_frame", [("l_ankle", "l_sole"), ("r_ankle", "r_sole")])
def test_foot_collision_box_is_the_published_sole(tree, foot, sole_frame):
    link = next(k for k in tree.findall("link") if k.get("name") == foot)
    collisions = link.findall("collision")
    assert len(collisions) == 1
    box = collisions[0].find("geometry/box")
    assert box is not None, f"{foot} collision is not a box"
    sx, sy, sz = _xyz(box, "size")
    cx, cy, cz = _xyz(collisions[0].find("origin"))
    assert (sx, sy) == pytest.approx(PUBLISHED_SOLE_XY_M, abs=1e-9)
    side = model.sole("left" if foot == "l_ankle" else "right")
    assert (cx - sx / 2, cx + sx / 2) == pytest.approx((side["x_min"], side["x_max"]), abs=1e-9)
    assert (cy - sy / 2, cy + sy / 2) == pytest.approx((side["y_min"], side["y_max"]), abs=1e-9)
    # bottom face on the sole plane, which is also where the l_sole/r_sole frame is
    assert cz - sz / 2 == pytest.approx(-PUBLISHED_FOOT_HEIGHT_M, abs=1e-9)
    sole_joint = next(j for j in tree.findall("joint") if j.find("child").get("link") == sole_frame)
    assert sole_joint.find("parent").get("link") == foot
    assert _xyz(sole_joint.find("origin")) == pytest.approx((0.0, 0.0, -PUBLISHED_FOOT_HEIGHT_M), abs=1e-9)


def test_feet_are_mirror_images():
    left, right = model.sole("left"), model.sole("right")
    assert (left["x_min"], left["x_max"]) == (right["x_min"], right["x_max"])
    assert (left["y_min"], left["y_max"]) == pytest.approx((-right["y_max"], -right["y_min"]))


# ---------------------------------------------------------------- postures
@pytest.mark.parametrize("posture", ["StandInit", "StandZero", "Crouch"])
def test_posture_has_all_26_joints_inside_limits(posture):
    table = model.posture(posture)
    assert set(table) == set(NAOQI_BODY)
    outside = {n: a for n, a in table.items()
               if not model.joint(n).lower <= a <= model.joint(n).upper}
    assert not outside, f"{posture}: outside the joint limits: {outside}"
    assert table["RHipYawPitch"] == table["LHipYawPitch"]  # one motor on the real robot


def test_unknown_posture_raises_keyerror_naming_it():
    with pytest.raises(KeyError, match="SitOnTheMoon"):
        model.posture("SitOnTheMoon")


def test_limits_arrays_follow_the_requested_order():
    lower, upper, velocity, effort = model.limits_arrays(("LKneePitch", "HeadYaw"))
    assert lower.tolist() == [model.joint("LKneePitch").lower, model.joint("HeadYaw").lower]
    assert upper.tolist() == [model.joint("LKneePitch").upper, model.joint("HeadYaw").upper]
    assert velocity.tolist() == [model.joint("LKneePitch").max_velocity, model.joint("HeadYaw").max_velocity]
    assert effort.tolist() == [model.joint("LKneePitch").max_effort, model.joint("HeadYaw").max_effort]
