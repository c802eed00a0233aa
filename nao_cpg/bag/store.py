"""What every part of nao_cpg.bag shares: its errors, the graph's topics and message types, and the
rosbags type store that knows them (pure Python, no rclpy)."""
from __future__ import annotations

import functools

from rosbags.typesys import Stores, get_typestore

STORAGES = ("mcap", "sqlite3")
# zstd: rosbag2 file mode (ros2 bag record --compression-mode file --compression-format zstd)
COMPRESSIONS = ("none", "zstd")

# The standard message types of the nao_cpg graph, by relative topic name (recorder_node's table).
MSGTYPES = {
    "joint_states": "sensor_msgs/msg/JointState",
    "joint_trajectory": "trajectory_msgs/msg/JointTrajectory",
    "odom": "nav_msgs/msg/Odometry",
    "imu": "sensor_msgs/msg/Imu",
    "cop": "geometry_msgs/msg/PointStamped",
    "com": "geometry_msgs/msg/PointStamped",
    "fsr": "std_msgs/msg/Float32MultiArray",
    "fallen": "std_msgs/msg/Bool",
    "clock": "rosgraph_msgs/msg/Clock",
    "cmd_vel": "geometry_msgs/msg/Twist",
    "move_to": "geometry_msgs/msg/Pose2D",
    "walk_node/walking": "std_msgs/msg/Bool",
    "cpg_node/output": "sensor_msgs/msg/JointState",
    "tf": "tf2_msgs/msg/TFMessage",
    "tf_static": "tf2_msgs/msg/TFMessage",
    "robot_description": "std_msgs/msg/String",
}
DEFAULT_TOPICS = ("joint_states", "joint_trajectory", "odom", "imu", "cop", "com", "fsr")
#: what the recorder adds to every bag (with its ``tf`` parameter): the robot and its TF tree
TF_TOPICS = ("tf", "tf_static", "robot_description")


class BagError(ValueError):
    """A bag that cannot be written or read as asked; the message names the bag and the problem."""


class BagRecoveredWarning(UserWarning):
    """A bag read from what its storage files hold, not from a closed bag's index (its recorder was
    killed, or its disk was full): the warning says what was recovered and what was left out."""


@functools.cache
def typestore():
    """The rosbags type store of ROS 2 kilted (its type hashes are the ones rclpy kilted uses)."""
    return get_typestore(getattr(Stores, "ROS2_KILTED", Stores.LATEST))


def topic_type(topic: str) -> str:
    """The message type of ``topic`` (relative or absolute name, or ``name=pkg/msg/Type``).

    Raises BagError for a name that is not in MSGTYPES and gives no type."""
    if "=" in topic:
        name, msgtype = topic.split("=", 1)
        if msgtype not in typestore().types:
            raise BagError(f"topic {name}: unknown message type {msgtype!r}")
        return msgtype
    rel = topic.strip("/")
    for name, msgtype in MSGTYPES.items():
        if rel == name or rel.endswith("/" + name):
            return msgtype
    raise BagError(f"topic {topic!r} has no known type (known: {', '.join(MSGTYPES)}; "
                   f"or give it as name=pkg/msg/Type)")


def encode(msg, msgtype: str | None = None) -> bytes:
    """CDR bytes of a rosbags message object (what a raw subscription would have received); the
    graph's own messages are packed faster by ``nao_cpg.cdr``."""
    return bytes(typestore().serialize_cdr(msg, msgtype or msg.__msgtype__))
