# Parameters of walk_node (ros2 run nao_cpg walk_node --ros-args --params-file <this file>).
# Every field of nao_cpg.walk.params.WalkParameters is a parameter of the same name; the main ones:
/**:
  ros__parameters:
    control_hz: 100             # the sim's control rate: one command per joint_states
    odometry_feedback: true     # re-plan moveTo footsteps from measured odom (false: open loop, repeatable)
    lookahead_s: 0.3            # each command plans this far ahead: a late command does not stall the robot
    max_step_x: 0.04            # NAOqi MaxStepX (m)
    max_step_y: 0.14            # NAOqi MaxStepY: largest lateral foot position (m)
    max_step_theta: 0.349       # NAOqi MaxStepTheta (rad)
    step_period_s: 0.42         # NAOqi MinStepPeriod (s): 1 / MaxStepFrequency
    step_height: 0.02           # NAOqi StepHeight (m)
    foot_separation: 0.1        # NAOqi FootSeparation (m)
    torso_height: 0.315         # torso above the soles while walking (m)
    arm_swing: false            # false: arms hold StandInit; true: ShoulderPitch swings, the elbow bends as its arm comes forward
