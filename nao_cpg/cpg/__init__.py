"""Adaptive Hopf oscillator CPGs (thesis ch. 3.1.3): learn recorded joint trajectories, reproduce
them, save/load the learned network (numpy + PyYAML, no ROS).

    from nao_cpg import bag, cpg
    cycles = bag.cut_cycles(t, q, period)                   # whole steady gait cycles, (T, J) per joint
    ts, qs = cycles.series()
    net, log = cpg.learn(ts, qs, cpg.CpgParameters(), fundamental_hz=1 / cycles.period_s,
                         joints=bag.WALK_JOINTS, source="data/reference_walk")   # eqs. 3.21-3.25
    log.stopped, log.learning_s, log.wall_s, log.rms_error  # what the learning did (per loop / period)
    t, Q = cpg.reproduce(net.copy(), 10.0, 0.01)            # F = 0, eqs. 3.26-3.28: (T,), (T, J)
    cpg.save(net, "out/cpg.yaml"); net = cpg.load("out/cpg.yaml")
    net.reproduce_step(0.01); net.output()                  # one control tick at a time (a node)
    net.learn_step(sample, 0.01)                            # or learn online, one tick at a time
    r = cpg.perturbation_response(net, dx=5.0)              # Fig. 3.1.6: pushed 2-2.5 s, r.recovered_s()

``network`` holds the equations (every line cites its equation), their integration and the
measurements behind the defaults; ``state`` the YAML file format. A blown-up state raises
``CpgDiverged`` naming the joint; bad parameters or input a ValueError naming the parameter; a bad
file ``CpgFileError`` (a ValueError).
"""
from .network import (COUPLINGS, DIVERGED_OMEGA_DT, INITS, MAX_OMEGA_DT, PHASE_REFERENCES, CpgDiverged,  # noqa: F401
                      CpgParameters, HopfCpg, LearningLog, Snapshot, StopRule, component_phases,
                      fundamental_frequency, initial_network, initial_omega, learn,
                      reproduce, substeps, REPRODUCTIONS, THESIS_FORM)
from .perturb import PerturbationResponse, perturbation_response  # noqa: F401
from .state import FORMAT, VERSION, CpgFileError, from_dict, load, save, to_dict  # noqa: F401
