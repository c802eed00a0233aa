# Parameters of replay_node (ros2 run nao_cpg replay_node --ros-args --params-file <this file>).
# "/**" applies them whatever the node's name or namespace.
/**:
  ros__parameters:
    bag: ""                   # rosbag2 folder to play ("" = set it later, then call ~/start)
    source: joint_states      # joint_states: the measured angles (as the thesis replayed them); joint_trajectory: the recorded commands
    loop: false               # start over at the end of the recording
    autostart: false          # start playing at once (needs bag)
