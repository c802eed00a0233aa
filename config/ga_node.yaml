# Parameters of ga_node (ros2 run nao_cpg ga_node --ros-args --params-file <this file>): the thesis'
# experiment 1 (5.2) over two worker namespaces /w0 and /w1, each holding a sim_node (lockstep) and a
# cpg_node (e.g. `ros2 run nao_cpg sim_node --ros-args -r __ns:=/w0 -p lockstep:=true`).
# A batch job: it exits when the run is complete; started again on the same output_dir it resumes.
/**:
  ros__parameters:
    experiment: 1                 # 1: epsilon, eta in [0.001, 1]; 2: + gamma, mu in [0.001, 2]; 3: the walker's
                                  # inputs and reflex gain (learned once); 0: genes/gene_ranges
    optimizer: ga                 # ga (pygad) or cmaes (CMA-ES on the same episodes)
    cmaes_sigma: 0.3              # CMA-ES: the first step, a fraction of each gene's range
    population: 30
    generations: 20
    crossover: 0.9                # single-point
    mutation: 0.2                 # probability per gene (redraw from the gene's range)
    elitism: 0.1                  # 3 of 30 kept unchanged
    seed: 0
    objective: thesis             # thesis = 1/(walkDistance + 0.01); distance_fall_penalty, cop_margin, heading,
                                  # robust_worst, robust_mean (each genes under every one of conditions)
    conditions: [""]              # the robust objectives' set ([""] = flat, push_backward, incline_up_6)
    episode_s: 20.0               # sim seconds per episode (fewer if the robot falls)
    validate_top: 5               # then the best 5 genes walk validate_s each on flat ground; best.yaml: the
                                  # farthest of them without a fall (0 = off: the lowest cost of the run's episodes)
    validate_s: 60.0
    workers: [/w0, /w1]
    joints: [LHipRoll, LHipPitch, LKneePitch, LAnklePitch, LAnkleRoll, RHipRoll, RHipPitch, RKneePitch, RAnklePitch, RAnkleRoll]
    max_learning_s: 150.0         # each episode's learning budget (the defaults converge in 129 s)
    output_dir: ga
    retries: 2
    call_timeout_s: 30.0
    learn_timeout_s: 300.0
    stall_s: 30.0
