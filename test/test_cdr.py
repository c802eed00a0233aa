"""nao_cpg.cdr's hand-packed CDR bytes are the messages they stand for: rosbags' deserialiser gives
the fields back, and rosbags' serialiser gives the same bytes (always installed, no rclpy needed);
the readers read what rosbags and rclpy serialise."""
import numpy as np
import pytest

from nao_cpg import cdr, model
from nao_cpg.bag import typestore

T = 12.345678901


def _decode(data: bytes, msgtype: str):
    return typestore().deserialize_cdr(data, msgtype)


def _same_bytes(data: bytes, msg) -> None:
    assert data == bytes(typestore().serialize_cdr(msg, msg.__msgtype__))


def _stamp_ok(header):
    assert header.stamp.sec == 12 and header.stamp.nanosec == 345678901


def test_joint_state():
    names = model.joint_names()
    rng = np.random.default_rng(0)
    q, dq, tau = rng.normal(size=(3, len(names)))
    data = cdr.joint_state(T, names, q, dq, tau)
    msg = _decode(data, "sensor_msgs/msg/JointState")
    _stamp_ok(msg.header)
    assert msg.header.frame_id == "" and list(msg.name) == list(names)
    assert np.array_equal(msg.position, q) and np.array_equal(msg.velocity, dq) and np.array_equal(msg.effort, tau)
    _same_bytes(data, msg)
    only_positions = _decode(cdr.joint_state(T, names[:3], q[:3]), "sensor_msgs/msg/JointState")
    assert np.array_equal(only_positions.position, q[:3]) and not len(only_positions.velocity)
    assert not len(only_positions.effort)


def test_odometry():
    data = cdr.odometry(T, (1.0, 2.0, 0.32), (0.0, 0.1, 0.0, 0.995), (0.1, 0.0, 0.0), (0.0, 0.0, 0.5))
    msg = _decode(data, "nav_msgs/msg/Odometry")
    _stamp_ok(msg.header)
    assert (msg.header.frame_id, msg.child_frame_id) == ("odom", "base_link")
    p, o, tw = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist
    assert (p.x, p.y, p.z, o.x, o.y, o.z, o.w) == (1.0, 2.0, 0.32, 0.0, 0.1, 0.0, 0.995)
    assert (tw.linear.x, tw.angular.z) == (0.1, 0.5) and not np.any(msg.pose.covariance)
    _same_bytes(data, msg)
    still = _decode(cdr.odometry(T, (0, 0, 0.3), (0, 0, 0, 1)), "nav_msgs/msg/Odometry")
    assert (still.twist.twist.linear.x, still.twist.twist.angular.z, still.pose.pose.position.z) == (0.0, 0.0, 0.3)


def test_tf_message_and_string():
    transforms = [("odom", "base_footprint", (1.0, 2.0, 0.0), (0.0, 0.0, 0.6, 0.8)),
                  ("base_link", "Neck", (0.0, 0.0, 0.1265), (0.0, 0.0, 0.2474, 0.9689))]
    data = cdr.tf_message(T, transforms)
    msg = _decode(data, "tf2_msgs/msg/TFMessage")
    assert len(msg.transforms) == 2
    for (parent, child, xyz, q), t in zip(transforms, msg.transforms):
        _stamp_ok(t.header)
        tr, rot = t.transform.translation, t.transform.rotation
        assert (t.header.frame_id, t.child_frame_id) == (parent, child)
        assert (tr.x, tr.y, tr.z, rot.x, rot.y, rot.z, rot.w) == (*xyz, *q)
    _same_bytes(data, msg)
    assert not _decode(cdr.tf_message(T, []), "tf2_msgs/msg/TFMessage").transforms
    urdf = '<robot name="NaoH25V40">\n  <link name="base_link"/>\n</robot>\n'
    text = _decode(cdr.string(urdf), "std_msgs/msg/String")
    assert text.data == urdf
    _same_bytes(cdr.string(urdf), text)


def test_the_head_of_a_trajectory_is_read_without_its_points():
    moving = cdr.joint_trajectory(12, 345678901, ["HeadYaw", "HeadPitch"], [0.1], [[0.2, 0.3]])
    assert cdr.read_trajectory_head(moving) == pytest.approx((T, 2))
    assert cdr.read_trajectory_head(cdr.joint_trajectory(12, 345678901, [])) == pytest.approx((T, 0))


def test_a_trajectory_reads_back_with_every_field_of_its_points():
    ts = typestore()
    Time, Duration = ts.types["builtin_interfaces/msg/Time"], ts.types["builtin_interfaces/msg/Duration"]
    Header, Point = ts.types["std_msgs/msg/Header"], ts.types["trajectory_msgs/msg/JointTrajectoryPoint"]
    f64 = lambda *v: np.array(v, float)  # noqa: E731
    points = [Point(f64(0.1, 0.2), f64(1.0, 2.0), f64(), f64(), Duration(0, 10_000_000)),
              Point(f64(0.3, 0.4), f64(), f64(3.0, 4.0), f64(5.0, 6.0), Duration(1, 5))]
    msg = ts.types["trajectory_msgs/msg/JointTrajectory"](Header(Time(12, 345678901), "base_link"),
                                                          ["HeadYaw", "HeadPitch"], points)
    stamp, names, got = cdr.read_joint_trajectory(bytes(ts.serialize_cdr(msg, msg.__msgtype__)))
    assert stamp == (12, 345678901) and names == ["HeadYaw", "HeadPitch"] and len(got) == 2
    for point, (q, dq, ddq, tau, from_start) in zip(points, got):
        fields = (point.positions, point.velocities, point.accelerations, point.effort)
        assert all(np.array_equal(want, have) for want, have in zip(fields, (q, dq, ddq, tau)))
        assert from_start == (point.time_from_start.sec, point.time_from_start.nanosec)
    for joints in (1, 2):  # the first point's positions padded to 8 bytes, or not
        times, q = [0.0, 0.01, 0.3, 1.0 + 1e-9], np.random.default_rng(joints).normal(size=(4, joints))
        ours = cdr.joint_trajectory(12, 345678901, ["HeadYaw", "HeadPitch"][:joints], times, q)
        msg = _decode(ours, "trajectory_msgs/msg/JointTrajectory")
        assert np.array_equal([p.positions for p in msg.points], q) and not len(msg.points[1].velocities)
        assert [(p.time_from_start.sec, p.time_from_start.nanosec) for p in msg.points] == \
            [(0, 0), (0, 10_000_000), (0, 300_000_000), (1, 1)]
        _same_bytes(ours, msg)
    assert cdr.read_joint_trajectory(cdr.joint_trajectory(12, 345678901, [])) == ((12, 345678901), [], [])


def test_imu():
    data = cdr.imu(T, (0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3), (0.0, 0.0, 9.81), "ImuTorsoAccelerometer_frame")
    msg = _decode(data, "sensor_msgs/msg/Imu")
    _stamp_ok(msg.header)
    assert msg.header.frame_id == "ImuTorsoAccelerometer_frame" and msg.orientation.w == 1.0
    assert (msg.angular_velocity.y, msg.linear_acceleration.z) == (0.2, 9.81)
    _same_bytes(data, msg)
    assert cdr.read_imu(data)[1:] == ((0.0, 0.0, 0.0, 1.0), (0.1, 0.2, 0.3))


@pytest.mark.parametrize("label", ["LFsrFL,LFsrFR", ""])
def test_float32_multi_array(label):
    values = np.arange(8, dtype=float) * 1.5
    data = cdr.float32_multi_array(values, label)
    msg = _decode(data, "std_msgs/msg/Float32MultiArray")
    dim = msg.layout.dim[0]
    assert (dim.label, dim.size, dim.stride, msg.layout.data_offset) == (label, 8, 8, 0)
    assert np.array_equal(msg.data, values.astype(np.float32))
    _same_bytes(data, msg)
    assert np.array_equal(cdr.read_float32_multi_array(data), values)


@pytest.mark.parametrize("frame", ["odom", "a_longer_frame_name"])
def test_point_stamped(frame):
    data = cdr.point_stamped(T, (0.1, -0.2, 0.26), frame)
    msg = _decode(data, "geometry_msgs/msg/PointStamped")
    _stamp_ok(msg.header)
    assert msg.header.frame_id == frame and (msg.point.x, msg.point.y, msg.point.z) == (0.1, -0.2, 0.26)
    _same_bytes(data, msg)


@pytest.mark.parametrize("value", [True, False])
def test_float32_and_clock(value):
    data = cdr.float32(0.0625 if value else -1.5)
    msg = _decode(data, "std_msgs/msg/Float32")
    assert msg.data == (0.0625 if value else -1.5)
    _same_bytes(data, msg)
    clk = _decode(cdr.clock(T), "rosgraph_msgs/msg/Clock")
    assert (clk.clock.sec, clk.clock.nanosec) == (12, 345678901)
    _same_bytes(cdr.clock(T), clk)


def test_joint_trajectory_with_points_and_without():
    names = model.joint_names()[:10]
    q = np.linspace(-1, 1, len(names))
    times = [0.01, 0.02, 0.3]
    data = cdr.joint_trajectory(12, 345678901, names, times, [q, 2 * q, 3 * q])
    msg = _decode(data, "trajectory_msgs/msg/JointTrajectory")
    _stamp_ok(msg.header)
    assert msg.header.frame_id == "" and list(msg.joint_names) == list(names) and len(msg.points) == 3
    for k, point in enumerate(msg.points):
        assert np.array_equal(point.positions, (k + 1) * q)
        assert not (len(point.velocities) or len(point.accelerations) or len(point.effort))
        assert point.time_from_start.sec * 1_000_000_000 + point.time_from_start.nanosec == round(times[k] * 1e9)
    _same_bytes(data, msg)
    empty = _decode(cdr.joint_trajectory(12, 345678901, [], [], []), "trajectory_msgs/msg/JointTrajectory")
    assert not empty.joint_names and not empty.points


def test_times_round_to_the_nanosecond_and_negative_ones_borrow_a_second():
    for t, expected in ((1.9999999996, (2, 0)), (0.0000000004, (0, 0)), (-0.25, (-1, 750_000_000))):
        clk = _decode(cdr.clock(t), "rosgraph_msgs/msg/Clock").clock
        assert (clk.sec, clk.nanosec) == expected


def test_readers_give_back_what_rosbags_serialised():
    types = typestore().types
    names = model.joint_names()
    q = np.random.default_rng(1).normal(size=len(names))
    header = types["std_msgs/msg/Header"](stamp=types["builtin_interfaces/msg/Time"](sec=12, nanosec=345678901),
                                          frame_id="torso")
    js = types["sensor_msgs/msg/JointState"](header=header, name=list(names), position=q,
                                             velocity=np.full(len(names), 0.5), effort=np.zeros(0))
    stamp, got_names, got_q = cdr.read_joint_state(bytes(typestore().serialize_cdr(js, js.__msgtype__)))
    assert stamp == (12, 345678901) and got_names == list(names) and np.array_equal(got_q, q)
    odom = _decode(cdr.odometry(T, (1.5, -0.25, 0.0), (0.0, 0.0, 0.0, 1.0)), "nav_msgs/msg/Odometry")
    odom.header.frame_id = "a_longer_odom_frame"  # moves the pose: the reader must follow the strings
    t, pose = cdr.read_odometry(bytes(typestore().serialize_cdr(odom, odom.__msgtype__)))
    assert t == pytest.approx(T, abs=1e-9) and pose == (1.5, -0.25, 0.0, 0.0, 0.0, 0.0, 1.0)
    value = types["std_msgs/msg/Float32"](data=-0.125)
    assert cdr.read_float32(bytes(typestore().serialize_cdr(value, value.__msgtype__))) == -0.125
    with pytest.raises(ValueError, match="little-endian"):
        cdr.read_joint_state(b"\x00\x00\x00\x00" + cdr.joint_state(T, names, q)[4:])


def test_readers_give_back_what_rclpy_serialised():
    """The graph's other publishers (rclpy message objects) reach cpg_node and the GA's episodes raw."""
    serialization = pytest.importorskip("rclpy.serialization")
    from nav_msgs.msg import Odometry
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float32
    serialize = serialization.serialize_message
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
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float32MultiArray, MultiArrayDimension
    imu = Imu()
    imu.header.stamp.sec, imu.header.stamp.nanosec, imu.header.frame_id = 12, 345678901, "imu_frame"
    imu.orientation.x, imu.orientation.y, imu.orientation.z, imu.orientation.w = 0.1, 0.2, 0.3, 0.9
    imu.angular_velocity.x, imu.angular_velocity.y, imu.angular_velocity.z = 1.0, -2.0, 3.0
    imu.linear_acceleration.z = 9.81
    assert cdr.read_imu(serialize(imu)) == ((12, 345678901), (0.1, 0.2, 0.3, 0.9), (1.0, -2.0, 3.0))
    fsr = Float32MultiArray(data=[0.5, 1.5, -2.0])
    fsr.layout.dim = [MultiArrayDimension(label="LFsrFL,LFsrFR", size=3, stride=3)]
    assert cdr.read_float32_multi_array(serialize(fsr)).tolist() == [0.5, 1.5, -2.0]
    assert cdr.read_float32_multi_array(serialize(Float32MultiArray())).tolist() == []
