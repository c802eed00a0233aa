# Parameters of recorder_node (ros2 run nao_cpg recorder_node --ros-args --params-file <this file>).
# "/**" applies them whatever the node's name or namespace.
/**:
  ros__parameters:
    output_dir: bags          # each ~/start writes a new bag folder rosbag2_YYYY_MM_DD-HH_MM_SS under it
    storage: mcap             # mcap or sqlite3
    compression: none         # none, or zstd (rosbag2 file mode: the storage file is compressed when the bag is closed)
    topics: [joint_states, joint_trajectory, odom, imu, cop, com, fsr]  # relative names (types: nao_cpg.bag.MSGTYPES; else name=pkg/msg/Type)
    autostart: false          # start recording at once (else call ~/start)
