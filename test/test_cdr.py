"""The sim's hand-packed CDR bytes deserialise, with rclpy, to the messages they stand for."""
import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from geometry_msgs.msg import PointStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Float32, Float32MultiArray  # noqa: E402

from nao_cpg import model  # noqa: E402
from nao_cpg.nodes import cdr  # noqa: E402

deserialize, serialize = rclpy_serialization.deserialize_message, rclpy_serialization.serialize_message
T = 12.345678901


def _stamp_ok(header, t=T):
    assert header.stamp.sec == 12 and header.stamp.nanosec == 345678901


def test_joint_state():
    names = model.joint_names()
    rng = np.random.default_rng(0)
    q, dq, tau = rng.normal(size=(3, len(names)))
    data = cdr.joint_state(T, names, q, dq, tau)
    msg = deserialize(data, JointState)
    _stamp_ok(msg.header)
    assert msg.header.frame_id == "" and list(msg.name) == list(names)
    assert np.array_equal(msg.position, q) and np.array_equal(msg.velocity, dq) and np.array_equal(msg.effort, tau)
    assert len(data) == len(serialize(msg))


def test_odometry():
    data = cdr.odometry(T, (1.0, 2.0, 0.32), (0.0, 0.1, 0.0, 0.995), (0.1, 0.0, 0.0), (0.0, 0.0, 0.5))
    msg = deserialize(data, Odometry)
    _stamp_ok(msg.header)
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    assert (p.x, p.y, p.z, o.x, o.y, o.z, o.w) == (1.0, 2.0, 0.32, 0.0, 0.1, 0.0, 0.995)
    assert (tw.linear.x, tw.angular.z) == (0.1, 0.5) and not np.any(msg.pose.covariance)
    assert len(data) == len(serialize(msg))


def test_imu():
    data = cdr.imu(T, (0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3), (0.0, 0.0, 9.81), "ImuTorsoAccelerometer_frame")
    msg = deserialize(data, Imu)
    _stamp_ok(msg.header)
    assert msg.header.frame_id == "ImuTorsoAccelerometer_frame" and msg.orientation.w == 1.0
    assert (msg.angular_velocity.y, msg.linear_acceleration.z) == (0.2, 9.81)
    assert len(data) == len(serialize(msg))


def test_float32_multi_array():
    values = np.arange(8, dtype=float) * 1.5
    data = cdr.float32_multi_array(values, "LFsrFL,LFsrFR")
    msg = deserialize(data, Float32MultiArray)
    assert msg.layout.dim[0].label == "LFsrFL,LFsrFR" and msg.layout.dim[0].size == 8
    assert np.allclose(msg.data, values)
    assert len(data) == len(serialize(msg))


@pytest.mark.parametrize("frame", ["odom", "a_longer_frame_name"])
def test_point_stamped(frame):
    msg = deserialize(cdr.point_stamped(T, (0.1, -0.2, 0.26), frame), PointStamped)
    _stamp_ok(msg.header)
    assert msg.header.frame_id == frame and (msg.point.x, msg.point.y, msg.point.z) == (0.1, -0.2, 0.26)


@pytest.mark.parametrize("value", [True, False])
def test_float32_and_clock(value):
    assert deserialize(cdr.float32(0.0625 if value else -1.5), Float32).data == (0.0625 if value else -1.5)
    clk = deserialize(cdr.clock(T), Clock)
    assert (clk.clock.sec, clk.clock.nanosec) == (12, 345678901)


def test_joint_trajectory_with_points_and_without():
    from trajectory_msgs.msg import JointTrajectory
    names = model.joint_names()[:10]
    q = np.linspace(-1, 1, len(names))
    times = [0.01, 0.02, 0.3]
    msg = deserialize(cdr.joint_trajectory(12, 345678901, names, times, [q, 2 * q, 3 * q]), JointTrajectory)
    _stamp_ok(msg.header)
    assert list(msg.joint_names) == list(names) and len(msg.points) == 3
    for k, point in enumerate(msg.points):
        assert np.array_equal(point.positions, (k + 1) * q)
        assert not (point.velocities or point.accelerations or point.effort)
        assert point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec == round(times[k] * 1e9)
    empty = deserialize(cdr.joint_trajectory(12, 345678901, [], [], []), JointTrajectory)
    assert not empty.joint_names and not empty.points


def test_readers_give_back_what_rclpy_serialised():
    names = model.joint_names()
    q = np.random.default_rng(1).normal(size=len(names))
    js = JointState(name=list(names), position=q.tolist(), velocity=[0.5] * len(names))
    js.header.stamp.sec, js.header.stamp.nanosec, js.header.frame_id = 12, 345678901, "torso"
    stamp, got_names, got_q = cdr.read_joint_state(serialize(js))
    assert stamp == (12, 345678901) and got_names == list(names) and np.array_equal(got_q, q)
    odom = Odometry(child_frame_id="base_link")
    odom.header.stamp.sec, odom.header.stamp.nanosec, odom.header.frame_id = 12, 345678901, "odom"
    odom.pose.pose.position.x, odom.pose.pose.position.y, odom.pose.pose.orientation.w = 1.5, -0.25, 1.0
    t, pose = cdr.read_odometry(serialize(odom))
    assert t == pytest.approx(T, abs=1e-9) and pose == (1.5, -0.25, 0.0, 0.0, 0.0, 0.0, 1.0)
    assert cdr.read_float32(serialize(Float32(data=-0.125))) == -0.125
    with pytest.raises(ValueError, match="little-endian"):
        cdr.read_joint_state(b"\x00\x00\x00\x00" + serialize(js)[4:])
