"""The TF tree of the shipped URDF (nao_cpg.model.tf): chained from the torso's odometry pose and the
joint angles it puts every link where pybullet has it, the soles on the ground of a standing robot,
base_footprint below the torso on the ground, and the fixed and moving joints apart."""
import math

import numpy as np
import pybullet as p
import pytest

from nao_cpg import model
from nao_cpg.files import package_file
from nao_cpg.model.tf import BASE, FOOTPRINT, ODOM, TfTree, quaternion_multiply


@pytest.fixture(scope="module")
def tree():
    return TfTree.from_file(package_file("urdf/nao.urdf"))


def _yaw(q) -> float:
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_fixed_joints_are_static_and_every_revolute_joint_moves(tree):
    static = {(parent, child) for parent, child, _, _ in tree.static()}
    assert (BASE, "torso") in static and ("l_ankle", "l_sole") in static
    moving = tree.moving({"HeadYaw": 0.5})
    assert len(moving) == len(model.joint_names())  # RHipYawPitch and the hands too
    assert {child for _, child, _, _ in moving} >= {"Neck", "l_ankle", "r_ankle"}
    (neck,) = [t for t in moving if t[1] == "Neck"]
    assert _yaw(neck[3]) == pytest.approx(0.5)
    # RHipYawPitch is one motor with LHipYawPitch: it follows unless given
    hips = {child: q for _, child, _, q in tree.moving({"LHipYawPitch": -0.3})}
    assert hips["LPelvis"] != (0.0, 0.0, 0.0, 1.0) and np.allclose(np.abs(hips["RPelvis"][:3]).sum(),
                                                                       np.abs(hips["LPelvis"][:3]).sum())


def test_the_footprint_is_on_the_ground_below_the_torso_and_turns_with_it(tree):
    q = quaternion_multiply((0.0, 0.0, math.sin(0.4), math.cos(0.4)), (math.sin(0.05), 0.0, 0.0, math.cos(0.05)))
    (odom, parent, xyz, heading), (_, child, up, tilt) = tree.footprint((1.0, 2.0, 0.33), q)
    assert (odom, parent, child) == (ODOM, FOOTPRINT, BASE)
    assert xyz == (1.0, 2.0, 0.0) and up == (0.0, 0.0, 0.33)
    assert _yaw(heading) == pytest.approx(0.8) and _yaw(tilt) == pytest.approx(0.0, abs=1e-12)
    assert np.allclose(quaternion_multiply(heading, tilt), q)


def test_the_chained_transforms_put_every_link_where_pybullet_has_it(tree, sim):
    sim.set_angles(["HeadYaw", "LShoulderPitch", "RElbowRoll", "LKneePitch"], [0.4, 0.6, 1.0, 0.7])
    sim.run(1.0)
    q, _, _ = sim.joint_state()
    torso = sim.torso()
    poses = tree.link_poses(torso.position, torso.orientation, dict(zip(model.joint_names(), q)))
    checked = 0
    for name, index in sim.link_index.items():
        if index < 0:
            continue
        s = p.getLinkState(sim.robot, index, computeForwardKinematics=True, physicsClientId=sim.client)
        position, orientation = poses[name]
        assert np.allclose(position, s[4], atol=2e-4), name
        assert abs(abs(float(np.dot(orientation, s[5]))) - 1.0) < 1e-5, name
        checked += 1
    assert checked >= 20


def test_a_standing_robot_has_its_soles_on_the_ground(tree, sim):
    sim.run(1.0)
    q, _, _ = sim.joint_state()
    torso = sim.torso()
    poses = tree.link_poses(torso.position, torso.orientation, dict(zip(model.joint_names(), q)))
    for sole in ("l_sole", "r_sole"):
        assert abs(poses[sole][0][2]) < 0.005, (sole, poses[sole][0])
    assert poses[FOOTPRINT][0][2] == 0.0 and poses["torso"][0][2] > 0.3
    assert np.allclose(poses[FOOTPRINT][0][:2], torso.position[:2])


def test_a_urdf_whose_root_is_not_base_link_is_refused():
    text = package_file("urdf/nao.urdf").read_text().replace('"base_link"', '"chassis"')
    with pytest.raises(ValueError, match="root must be 'base_link'.*chassis"):
        TfTree(text)
