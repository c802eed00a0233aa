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

Every unreadable bag (missing, not a bag, truncated to nothing, empty, lacking the topic) raises
``BagError`` (a ValueError) with a message naming the bag and the problem. A bag that was not closed
(recorder killed, disk full) is read from its storage files' whole chunks / commits, with a
``BagRecoveredWarning``; ``bag.reindex(path)`` (``nao-cpg bag reindex``) rebuilds its metadata.yaml.
"""
from .analysis import (Cycles, SteadyWalk, autocorrelation, cut_cycles, dominant_frequencies,  # noqa: F401
                       gait_period, interp_lowpass, resample, spectrum, steady_cycles, walking_span)
from .io import (COMPRESSIONS, DEFAULT_TOPICS, MSGTYPES, STORAGES, BagError, BagInfo, BagRecoveredWarning,  # noqa: F401
                 BagWriter, Command,
                 ImuData, JointStates, Odometry, TopicData, TopicInfo, commands, encode,
                 encode_float32_array, encode_joint_state, encode_joint_trajectory, encode_odometry,
                 encode_point_stamped, fsr, imu, info, joint_states, new_bag_path, odometry, points,
                 read_messages, read_raw, read_topic, sim_time_of, topic_type, typestore, write_bag)
from .recovery import Reindexed, reindex  # noqa: F401
from .replay import SOURCES, Replay, Step  # noqa: F401
from ..model import LEG_JOINTS, WALK_JOINTS  # noqa: F401  (the thesis' 10 leg / 18 walking joints)
