"""rosbag2 bags of the nao_cpg graph: write them, read them into numpy, analyse and replay the
recorded gait (pure Python: rosbags + numpy, no rclpy).

    from nao_cpg import bag
    with bag.BagWriter("runs/walk1") as w:                 # mcap (default) or storage="sqlite3"
        w.write("/joint_states", "sensor_msgs/msg/JointState", t_ns, cdr_bytes)
    bag.info("runs/walk1").topics                         # {"/joint_states": TopicInfo(...), ...}
    js = bag.joint_states("runs/walk1")                    # js.t, js.names, js.position (T x J), ...
    t, q = bag.resample(js.t, js.select(bag.LEG_JOINTS), 100.0)
    period = bag.gait_period(t, q)                         # s, one stride
    cycles = bag.cut_cycles(t, q, period)                  # whole cycles, min/max per joint
    freqs, amps = bag.dominant_frequencies(t, q, n=10)    # per joint, strongest first (Fig. 4.1.4)

The graph's messages as CDR bytes (what ``write()`` takes) come from ``nao_cpg.cdr``; any rosbags
message object's from ``bag.encode(msg)``.

Where things are: ``store`` (errors, topic types, the type store), ``writer`` (``BagWriter``) on
``storage`` (rosbags' writers made to flush), ``reader`` (``info``, ``read_raw``, ``read_messages``),
``arrays`` (topics as numpy arrays), ``analysis`` (gait period, cycles, spectra), ``replay``; bags that
were not closed: ``scan`` on ``mcap_file`` / ``sqlite_file``, and ``recovery`` (``reindex``).

Every unreadable bag (missing, not a bag, truncated to nothing, empty, lacking the topic) raises
``BagError`` (a ValueError) with a message naming the bag and the problem. A bag that was not closed
(recorder killed, disk full) is read from its storage files' whole chunks / commits, with a
``BagRecoveredWarning``; ``bag.reindex(path)`` (``nao-cpg bag reindex``) rebuilds its metadata.yaml.
"""
from ..model import LEG_JOINTS, WALK_JOINTS  # the thesis' 10 leg / 18 walking joints
from .analysis import (Cycles, SteadyWalk, autocorrelation, cut_cycles, dominant_frequencies, gait_period,
                       interp_lowpass, resample, spectrum, steady_cycles, walking_span)
from .arrays import (Command, ImuData, JointStates, Odometry, TopicData, commands, fsr, imu, joint_states, odometry,
                     points, read_topic, sim_time_of)
from .reader import BagInfo, TopicInfo, info, read_messages, read_raw
from .recovery import Reindexed, reindex
from .replay import SOURCES, Replay, Step
from .store import (COMPRESSIONS, DEFAULT_TOPICS, MSGTYPES, STORAGES, TF_TOPICS, BagError, BagRecoveredWarning,
                    encode, topic_type, typestore)
from .writer import BagWriter, new_bag_path, write_bag

__all__ = [
    "LEG_JOINTS", "WALK_JOINTS",
    "Cycles", "SteadyWalk", "autocorrelation", "cut_cycles", "dominant_frequencies", "gait_period",
    "interp_lowpass", "resample", "spectrum", "steady_cycles", "walking_span",
    "Command", "ImuData", "JointStates", "Odometry", "TopicData", "commands", "fsr", "imu", "joint_states",
    "odometry", "points", "read_topic", "sim_time_of",
    "BagInfo", "TopicInfo", "info", "read_messages", "read_raw",
    "Reindexed", "reindex",
    "SOURCES", "Replay", "Step",
    "COMPRESSIONS", "DEFAULT_TOPICS", "MSGTYPES", "STORAGES", "TF_TOPICS", "BagError", "BagRecoveredWarning",
    "encode",
    "topic_type", "typestore",
    "BagWriter", "new_bag_path", "write_bag",
]
