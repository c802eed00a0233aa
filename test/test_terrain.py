"""The ``terrain`` study as a user runs it (the library, no ROS): a cheap configuration (one trial,
flat ground and the 4° incline up) with the reference walk and a CPG learned from the shipped bag.
Flat ground succeeds for both gaits; terrain.yaml says what the returned study says; the same
arguments give the same trials, another seed other feature positions; no CPG file, a clear error."""
import os

import pytest
import yaml

from nao_cpg import model
from nao_cpg.stages import StageError
from nao_cpg.stages import default_cpg_file
from checks import learned_folder
from nao_cpg.stages.terrain import FEATURE_START_M, SUCCESS_M, TERRAIN_NAMES, TERRAINS, run_terrain_study, trial_setup

CHEAP = dict(trials=1, terrains=("flat", "incline_up_4"), workers=2, log=lambda *a: None)


@pytest.fixture(scope="module")
def learned(tmp_path_factory):
    """An output folder with cpg.yaml as `nao-cpg learn` saves it (checks.learned_folder)."""
    return learned_folder(tmp_path_factory.mktemp("terrain") / "out")


@pytest.fixture(scope="module")
def study(learned):
    return run_terrain_study(learned, **CHEAP)


def test_the_thesis_grounds_are_all_there():
    assert TERRAIN_NAMES == ("flat", "step_down_1cm", "incline_up_4", "incline_down_4", "incline_up_6",
                             "incline_down_6", "rough")
    by = {t.name: t for t in TERRAINS}
    assert by["step_down_1cm"].kind == "step" and by["step_down_1cm"].step_height_m == -0.01
    assert [by[f"incline_{d}_{a}"].incline_deg for d in ("up", "down") for a in (4, 6)] == [4, 6, -4, -6]
    assert by["rough"].kind == "rough" and by["rough"].rough_amplitude_m == 0.01
    thesis = by["incline_up_4"].thesis, by["incline_up_6"].thesis, by["step_down_1cm"].thesis
    assert thesis == ("100 %", "50 %", "fine")


def test_both_gaits_walk_one_metre_on_flat_ground(study):
    for gait in ("reference", "cpg"):
        cell = study.cell(gait, "flat")
        (trial,) = cell.trials
        print(f"{gait} flat: {trial.outcome} at {trial.reached_m:.3f} m after {trial.sim_s:.1f} s sim "
              f"({trial.wall_s:.1f} s wall)")
        assert trial.outcome == "reached" and not trial.fell
        assert trial.reached_m >= SUCCESS_M and trial.sim_s < study.timeout_s
        assert (cell.successes, cell.rate) == (1, 1.0)
    assert study.cpg_joints == list(model.WALK_JOINTS)
    incline = study.cell("cpg", "incline_up_4").trials[0]
    assert FEATURE_START_M[0] <= incline.feature_start_m <= FEATURE_START_M[1]
    assert study.cell("cpg", "flat").trials[0].feature_start_m is None


def test_terrain_yaml_matches_the_study_and_the_table(study, learned):
    doc = yaml.safe_load((learned / "terrain.yaml").read_text())
    assert doc["cpg_file"] == str(learned / "cpg.yaml") and doc["trials"] == 1 and doc["seed"] == 0
    assert doc["terrains"] == ["flat", "incline_up_4"] and doc["gaits"] == ["reference", "cpg"]
    for gait in study.gaits:
        for name in study.terrains:
            cell, entry = study.cell(gait, name), doc["results"][gait][name]
            assert (entry["trials"], entry["successes"], entry["rate"]) == (len(cell.trials), cell.successes, cell.rate)
            for trial, run in zip(cell.trials, entry["runs"], strict=True):
                assert run["seed"] == trial.seed and run["feature_start_m"] == trial.feature_start_m
                assert run["reached_m"] == trial.reached_m and run["sim_s"] == trial.sim_s
                assert run["fell"] == trial.fell and run["success"] == trial.success
    table = study.table_markdown()
    print(table)
    lines = table.splitlines()
    assert lines[0] == "| terrain | reference | cpg | real NAO (thesis) |"
    assert lines[2] == "| flat | 100 % (1/1) | 100 % (1/1) | - |"
    inc = study.cell("reference", "incline_up_4"), study.cell("cpg", "incline_up_4")
    assert lines[3] == (f"| incline_up_4 | {inc[0].successes * 100} % ({inc[0].successes}/1) | "
                        f"{inc[1].successes * 100} % ({inc[1].successes}/1) | 100 % |")


def test_same_seed_same_trial_other_seed_other_ground(study, learned, tmp_path):
    again = run_terrain_study(tmp_path, trials=1, gaits=("cpg",), terrains=("incline_up_4",),
                              cpg_file=learned / "cpg.yaml", log=lambda *a: None)
    a, b = study.cell("cpg", "incline_up_4").trials[0], again.cell("cpg", "incline_up_4").trials[0]
    print(f"incline from {a.feature_start_m:.3f} m: {a.outcome} at {a.reached_m:.4f} m / {b.reached_m:.4f} m")
    assert (a.seed, a.feature_start_m, a.reached_m, a.max_reached_m, a.fell, a.sim_s, a.outcome) == \
        (b.seed, b.feature_start_m, b.reached_m, b.max_reached_m, b.fell, b.sim_s, b.outcome)
    case = {t.name: t for t in TERRAINS}
    starts = {trial_setup(case["incline_up_4"], s, k)["feature_start_m"] for s in range(3) for k in range(3)}
    assert len(starts) == 9 and all(FEATURE_START_M[0] <= x <= FEATURE_START_M[1] for x in starts)
    rough = {trial_setup(case["rough"], 0, k)["rough_seed"] for k in range(3)}
    assert len(rough) == 3 and None not in rough


def test_without_a_cpg_file_the_study_says_which_files_it_looked_for(tmp_path):
    with pytest.raises(StageError) as err:
        run_terrain_study(tmp_path, **CHEAP)
    assert "cpg_tuned.yaml" in str(err.value) and "cpg.yaml" in str(err.value)
    assert not (tmp_path / "terrain.yaml").exists()
    (tmp_path / "cpg.yaml").write_text("x")
    assert default_cpg_file(tmp_path) == tmp_path / "cpg.yaml"
    (tmp_path / "cpg_tuned.yaml").write_text("x")
    assert default_cpg_file(tmp_path) == tmp_path / "cpg_tuned.yaml"  # the tuned gait first
    tuned_ns = (tmp_path / "cpg_tuned.yaml").stat().st_mtime_ns
    os.utime(tmp_path / "cpg.yaml", ns=(tuned_ns + 10**9, tuned_ns + 10**9))  # `nao-cpg learn` again
    assert default_cpg_file(tmp_path) == tmp_path / "cpg.yaml", "walked a tuned CPG older than the learned one"
    with pytest.raises(StageError, match="cannot load the CPG"):
        run_terrain_study(tmp_path, **CHEAP)
    with pytest.raises(StageError, match="terrains must be"):
        run_terrain_study(tmp_path, terrains=("moon",), gaits=("reference",))


def test_the_walker_gait_is_the_cpg_with_its_feedback_and_walks_one_metre_on_flat_ground(learned, tmp_path):
    # experiment 3's best by CMA-ES (bench/README.md), beside the untuned walker
    fast = {"cadence": 1.447, "sagittal": 1.442, "lateral": 1.207, "lean_rad": 0.072, "width_rad": 0.091,
            "balance_pitch": 0.021}
    study = run_terrain_study(learned, trials=1, gaits=("cpg", "walker", "walker_tuned"), terrains=("flat",),
                              workers=2, log=lambda *a: None, walker_params=fast)
    (trial,) = study.cell("walker", "flat").trials
    (tuned,) = study.cell("walker_tuned", "flat").trials
    print(f"walker flat: {trial.outcome} at {trial.reached_m:.3f} m after {trial.sim_s:.1f} s sim; "
          f"tuned: {tuned.outcome} after {tuned.sim_s:.1f} s")
    assert trial.outcome == tuned.outcome == "reached" and not trial.fell
    assert tuned.sim_s < 0.7 * trial.sim_s  # the faster gait: the metre sooner
    assert study.cpg_joints == list(model.WALK_JOINTS)
    assert yaml.safe_load((learned / "terrain.yaml").read_text())["walker_params"] == fast
    with pytest.raises(StageError, match="walker"):
        run_terrain_study(learned, gaits=("legs",), log=lambda *a: None)
    with pytest.raises(StageError, match="give --walker-params"):
        run_terrain_study(learned, gaits=("walker_tuned",), log=lambda *a: None)
    with pytest.raises(StageError, match="add walker_tuned"):
        run_terrain_study(learned, gaits=("walker",), walker_params=fast, log=lambda *a: None)
