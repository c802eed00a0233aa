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
    net.body_tau = 4.0                                      # one rhythm for the body (Righetti & Ijspeert 2006)
    f = cpg.DriveFilter(1 / net.fundamental_hz); f.target = cpg.Drive(cadence=1.1, sagittal=1.2)
    f.step(net, 0.01); net.reproduce_step(0.01)             # the walker's inputs, ramped over a cycle
    w = walker.Walker(net, start, 0.01, walker.STEERED)     # (from nao_cpg.cpg import walker) the walker:
    w.target = cpg.Drive(turn=0.2); w.step(senses)          # inputs, feedback, turning: angles for w.names

Where things are: ``parameters`` the constants (``CpgParameters``) and the sub-step split;
``kernel`` the compiled integration loop (every line cites its equation); ``network`` the network
(``HopfCpg``: its state, one control period of learning or reproduction, ``reproduce``); ``initial``
where learning starts; ``learning`` the learning loop, its stop rule and log; ``state`` the YAML file
format; ``teach`` the teaching signal from a bag; ``perturb`` the recovery after a push; ``player``
a network driving the robot; ``drive`` the walker's modulation inputs (cadence, swing, posture,
turning); ``feedback`` and ``walker`` the CPG walker with its sensory feedback; ``calibration`` its
map from cmd_vel. The measurements behind the defaults: docs/cpg.md. A blown-up state
raises ``CpgDiverged`` naming the joint; bad parameters or input a ValueError naming the parameter; a
bad file ``CpgFileError`` (a ValueError).
"""
from .drive import Drive, DriveFilter
from .initial import component_phases, fundamental_frequency, initial_network, initial_omega
from .learning import LearningLog, Snapshot, StopRule, learn
from .network import CpgDiverged, HopfCpg, reproduce
from .parameters import (COUPLINGS, DIVERGED_OMEGA_DT, INITS, MAX_OMEGA_DT, PHASE_REFERENCES,
                         REPRODUCTIONS, THESIS_FORM, CpgParameters, substeps)
from .perturb import PerturbationResponse, perturbation_response
from .state import FORMAT, VERSION, CpgFileError, from_dict, load, save, to_dict

__all__ = ["COUPLINGS", "DIVERGED_OMEGA_DT", "FORMAT", "INITS", "MAX_OMEGA_DT", "PHASE_REFERENCES", "REPRODUCTIONS",
           "THESIS_FORM", "VERSION", "CpgDiverged", "CpgFileError", "CpgParameters", "Drive", "DriveFilter", "HopfCpg",
           "LearningLog",
           "PerturbationResponse", "Snapshot", "StopRule", "component_phases", "from_dict", "fundamental_frequency",
           "initial_network", "initial_omega", "learn", "load", "perturbation_response", "reproduce", "save",
           "substeps", "to_dict"]
