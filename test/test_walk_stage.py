"""The ``walk`` stage as a user runs it: sim_node (lockstep) + cpg_node + recorder_node processes;
the CPG that ``learn`` wrote walks the robot forward by itself without a fall, walk.yaml says what
the bag's odometry shows and the bag's commands drive the CPG's joints; with a GA-style params file
cpg_node learns with those genes first (and the joints asked for); without a model the stage says
to run ``nao-cpg learn``; Ctrl-C leaves the bag recorded so far readable and no node behind."""
import shutil
import time

import pytest
import yaml

from nao_cpg import bag, cpg
from nao_cpg.model import LEG_JOINTS
from nao_cpg.stages import StageError
from nao_cpg.stages.course import parse_course
from nao_cpg.stages.walk import walk_cpg

from checks import check_walk_bag, learned_folder, node_processes_under

pytestmark = pytest.mark.graph
SECONDS = 6.0
# measured here: 0.366 m in 6 s (1.65 m in 20 s) with the 18 joints learned by `nao-cpg learn`; the
# first ~2 s are the move to the learned means and the swing fading in
MIN_DISTANCE_M = 0.25


def _quiet(*_):
    pass


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """An output folder holding cpg.yaml as `nao-cpg learn --no-rates` writes it (from the shipped bag)."""
    return learned_folder(tmp_path_factory.mktemp("walk_stage") / "out")


def test_without_a_model_the_stage_says_to_run_learn(tmp_path):
    with pytest.raises(StageError, match="nao-cpg learn"):
        walk_cpg(tmp_path / "empty", seconds=SECONDS, log=_quiet)
    with pytest.raises(StageError, match="no params file"):
        walk_cpg(tmp_path / "empty", params_file=tmp_path / "best.yaml", log=_quiet)
    (tmp_path / "bad.yaml").write_text("epsilon: 0.5\n")
    with pytest.raises(StageError, match="not a ROS params file"):
        walk_cpg(tmp_path / "empty", params_file=tmp_path / "bad.yaml", log=_quiet)
    assert not (tmp_path / "empty" / "graph_walk").exists()  # nothing started


def test_a_course_needs_a_calibrated_model(learned):
    with pytest.raises(StageError, match="no calibration.*nao-cpg calibrate"):
        walk_cpg(learned, course=parse_course(["0.08,0,4"]), log=_quiet)


def test_the_learned_cpg_walks_forward_without_a_fall_into_a_bag(learned):
    lines = []
    wall = time.monotonic()
    walked = walk_cpg(learned, seconds=SECONDS, log=lines.append)
    wall = time.monotonic() - wall
    print(f"walk stage: {walked.distance_m:.3f} m in {walked.walk_s:.2f} s ({walked.forward_m:+.3f} forward, "
          f"{walked.lateral_m:+.3f} lateral, heading {walked.heading_deg:+.1f} deg), fell {walked.fell}; "
          f"{wall:.1f} s wall")
    assert any(line.startswith("[walk] t=") for line in lines) and "no fall" in lines[-1]
    net = cpg.load(learned / "cpg.yaml")
    assert walked.model == str((learned / "cpg.yaml").resolve()) and walked.params_file is None
    assert walked.joints == list(net.joints) and len(walked.joints) == 18
    assert not walked.fell and walked.walk_s == pytest.approx(SECONDS, abs=1e-6)
    assert walked.distance_m > MIN_DISTANCE_M and walked.forward_m > MIN_DISTANCE_M
    assert abs(walked.lateral_m) < 0.1 and abs(walked.heading_deg) < 15
    summary = yaml.safe_load((learned / "walk.yaml").read_text())
    assert summary == yaml.safe_load(walked.to_yaml()) and summary["bag"] == str(learned / "cpg_walk")
    assert walked.bag == learned / "cpg_walk" and not list((learned / "graph_walk" / "bags").iterdir())
    check_walk_bag(walked, net.joints)
    assert bag.odometry(walked.bag).xyz[:, 2].min() > 0.29  # the torso never came down
    assert node_processes_under(learned) == ""


def test_a_params_file_learns_the_genes_in_cpg_node_and_walks(learned, tmp_path):
    # best.yaml as nao_cpg.ga.driver writes it: a comment line, then the genes for every node
    best = tmp_path / "best.yaml"
    best.write_text("# nao_cpg GA best: objective thesis, cost 0.6, distance 1.6 m, fell False, generation 1, seed 0\n"
                    + yaml.safe_dump({"/**": {"ros__parameters": {"epsilon": 0.7, "eta": 0.4}}}, sort_keys=False))
    before = (learned / "cpg.yaml").read_bytes()
    walked = walk_cpg(learned, seconds=SECONDS, params_file=best, joints=LEG_JOINTS, log=_quiet)
    print(f"tuned walk (legs only): {walked.distance_m:.3f} m in {walked.walk_s:.2f} s, fell {walked.fell}; "
          f"{walked.learned}")
    tuned = cpg.load(learned / "cpg_tuned.yaml")
    assert (tuned.params.epsilon, tuned.params.eta) == (0.7, 0.4)  # learned here, with the genes given
    assert tuned.joints == LEG_JOINTS and walked.joints == list(LEG_JOINTS)
    assert walked.learned.startswith(f"learned {len(LEG_JOINTS)} joints") and "reference_walk" in walked.learned
    assert (learned / "cpg.yaml").read_bytes() == before  # the untuned model is left alone
    assert walked.model == str((learned / "cpg_tuned.yaml").resolve()) and walked.params_file == str(best)
    assert walked.bag == learned / "cpg_walk_tuned"
    assert yaml.safe_load((learned / "walk_tuned.yaml").read_text()) == yaml.safe_load(walked.to_yaml())
    assert not walked.fell and walked.forward_m > MIN_DISTANCE_M
    check_walk_bag(walked, LEG_JOINTS)
    assert node_processes_under(learned) == ""


def test_ctrl_c_mid_walk_leaves_a_readable_bag_and_no_node(learned, tmp_path):
    out = tmp_path / "interrupted"
    shutil.copy(learned / "cpg.yaml", out.parent / "model.yaml")

    def ctrl_c_on_the_first_progress_line(line):
        if line.startswith("[walk] t="):  # 2 s of sim time walked
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        walk_cpg(out, seconds=60.0, model_file=out.parent / "model.yaml", log=ctrl_c_on_the_first_progress_line)
    assert node_processes_under(out) == ""
    assert not (out / "walk.yaml").exists() and not (out / "cpg_walk").exists()
    (partial,) = list((out / "graph_walk" / "bags").iterdir())
    assert len(bag.joint_states(partial).t) >= 150  # the recorder closed what it had (2 s of sim time)
