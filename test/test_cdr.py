"""The sim's hand-packed CDR bytes deserialise, with rclpy, to the messages they stand for."""
import numpy as np
import pytest

rclpy_serialization = pytest.importorskip("rclpy.serialization")
from geometry_msgs.msg import PointStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Imu, JointState  # noqa: E402
from std_msgs.msg import Bool, Float32, Float32MultiArray  # noqa: E402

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
def test_bool_and_clock(value):
    assert deserialize(cdr.boolean(value), Bool).data is value
    assert deserialize(cdr.float32(0.0625 if value else -1.5), Float32).data == (0.0625 if value else -1.5)
    clk = deserialize(cdr.clock(T), Clock)
    assert (clk.clock.sec, clk.clock.nanosec) == (12, 345678901)
