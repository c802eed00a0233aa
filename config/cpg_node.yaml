# Parameters of cpg_node (ros2 run nao_cpg cpg_node --ros-args --params-file <this file>).
# "/**" applies them whatever the node's name or namespace. Changed at run time with
# `ros2 param set` (set_parameters), they take effect at the next ~/learn or ~/start.
/**:
  ros__parameters:
    use_sim_time: true
    model_file: cpg.yaml          # written by ~/learn, read by ~/start when nothing was learned yet
    teach_bag: ""                 # "" = the shipped reference walk (share/nao_cpg/data/reference_walk)
    teach_source: joint_trajectory  # the walk's commands; joint_states = the measured angles (as the thesis)
    joints: [LShoulderPitch, LShoulderRoll, LElbowYaw, LElbowRoll, LHipRoll, LHipPitch, LKneePitch, LAnklePitch, LAnkleRoll,
             RShoulderPitch, RShoulderRoll, RElbowYaw, RElbowRoll, RHipRoll, RHipPitch, RKneePitch, RAnklePitch, RAnkleRoll]
    rate_hz: 100                  # the sim's control rate: one command per joint_states
    n_oscillators: 9              # N per joint (thesis: 9)
    epsilon: 0.9                  # eqs. 3.21/3.23 (thesis: 0.08 good, 10.5 fast)
    eta: 0.5                      # eq. 3.24 (thesis: 0.02 good, 10.9 fast)
    gamma: 8.0                    # eq. 3.21-3.22: return rate to the limit cycle
    mu: 1.0                       # squared radius of the limit cycle
    tau: 3.0                      # coupling to oscillator 0 (eqs. 3.21, 3.26)
    coupling: phase               # phase: tau sin(psi - theta - phi), psi = R theta0 (eq. 3.25's argument); printed: tau sin(theta - phi)
    phase_reference: integral     # psi = integral of R dtheta0 (steady while omega learns); product: R theta0 as printed
    init: harmonics               # initial omega: harmonics of the FFT's fundamental; uniform: over its band (thesis)
    init_phase: true              # oscillators start at the phase of their component (false: x = sqrt(mu), y = 0, thesis)
    reproduction: locked          # after learning: learned phases held, coupling turns the phase; thesis: eqs. 3.26-3.28 as printed
    offset_rate: 0.5              # learning rate of each joint's mean
    integration_hz: 1000.0        # sub-steps per second (omega*dt << 1)
    max_learning_s: 200.0         # learning stops at convergence or after this much teaching signal
    move_s: 1.0                   # start: from the measured posture to the learned means
    ramp_cycles: 2.0              # start: gait cycles over which the swing fades in
    lookahead_s: 0.3              # each command plans this far ahead: a late command does not stall the robot
    autostart: false              # walk at once (learning model_file from teach_bag first if it does not exist)
