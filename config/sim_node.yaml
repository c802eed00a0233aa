# Parameters of sim_node (ros2 run nao_cpg sim_node --ros-args --params-file <this file>).
# "/**" applies them whatever the node's name or namespace.
/**:
  ros__parameters:
    urdf: ""                  # "" = the package's urdf/nao.urdf
    gui: false                # pybullet GUI window (needs a display)
    physics_hz: 200           # physics steps per second, an integer multiple of control_hz
    control_hz: 100           # joint_states & sensors published, commands applied, per control tick
    real_time_factor: 1.0     # 1 = real time, 0 = as fast as possible (else 0.01-100)
    lockstep: false           # wait (bounded) for the controller's command each tick: deterministic
    lockstep_timeout_s: 1.0   # longest wait for a command (wall seconds, up to 60)
    pause_at_s: 0.0           # pause once the state of this sim time (s) is published (0 = never)
    start_paused: false       # start with the physics paused: nothing is published until unpause_physics
    pause_on_fall: false      # pause once the state in which fallen turns true is published
    push_s: 0.1               # how long a push on push (geometry_msgs/WrenchStamped) acts: impulse = force x push_s
    fraction_max_speed: 0.3   # setAngles speed fraction of one-point trajectories (thesis: 0.3)
    initial_posture: StandInit  # StandInit, StandZero or Crouch
    terrain: flat             # flat, incline, step, rough (the terrain parameters set while running: from the next reset)
    terrain_incline_deg: 4.0
    terrain_step_height_m: -0.01
    terrain_distance_m: 0.3
    terrain_rough_amplitude_m: 0.01
    seed: 0
    solver_iterations: 50
    tf_joints: true           # tf (where tf2_msgs is): the joints too; false when robot_state_publisher runs
