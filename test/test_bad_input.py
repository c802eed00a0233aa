"""The command line's bad-input corpus: each bad argument or output folder is refused with one line
that names it, an exit code of its own (README: 2 bad input, 3 a GA checkpoint it cannot resume) and
no traceback, before any node process or simulation starts."""
import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from nao_cpg import ga
from nao_cpg.cli import parser

from test_ga import synthetic

NAO_CPG = Path(sys.executable).parent / "nao-cpg"
OUTPUT_COMMANDS = ["ga", "learn", "record", "demo", "walk", "terrain", "push", "calibrate", "report"]
SMALL_GA = ["--population", "4", "--generations", "1", "--episode-s", "5", "--validate-top", "0"]


def nao_cpg(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(NAO_CPG), *args], capture_output=True, text=True, timeout=timeout)


def refused(run: subprocess.CompletedProcess, code: int, *words: str) -> str:
    """The one line the refusal printed; asserts its exit code, that it names ``words``, no traceback."""
    lines = run.stderr.strip().splitlines()
    assert run.returncode == code, run.stdout + run.stderr
    assert len(lines) == 1 and "Traceback" not in run.stderr, run.stderr
    assert all(w in lines[0] for w in words), lines[0]
    return lines[0]


def finished_run(out: Path, **values) -> ga.GaRun:
    """A finished GA run in ``out/ga``, as `nao-cpg ga` with ``values`` would have left it (a synthetic episode)."""
    run = ga.ga_run(values)
    ga.run_ga(run.settings, synthetic, out / "ga", log=lambda _: None, fixed=run.fixed,
              conditions={"episode_s": run.episode_s})
    return run


def subcommands() -> dict[str, argparse.ArgumentParser]:
    (sub,) = [a for a in parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


# ------------------------------------------------------------------ --output
@pytest.mark.parametrize("command", OUTPUT_COMMANDS)
def test_an_unwritable_output_is_one_line_and_exit_2(command):
    refused(nao_cpg(command, "--output", "/proc/x"), 2, "cannot write the output folder /proc/x")


@pytest.mark.parametrize("command", OUTPUT_COMMANDS)
def test_an_output_that_is_a_file_is_one_line_and_exit_2(command, tmp_path):
    file = tmp_path / "results.txt"
    file.write_text("not a folder\n")
    refused(nao_cpg(command, "--output", str(file)), 2, f"cannot write the output folder {file}")
    assert file.read_text() == "not a folder\n"


def test_a_picture_into_an_unwritable_folder_is_one_line_and_exit_2():
    refused(nao_cpg("picture", "--output", "/proc/x/robot.png"), 2, "cannot write the output folder /proc/x")


def test_every_subcommand_that_writes_an_output_is_in_the_corpus():
    with_output = {name for name, p in subcommands().items()
                   if any("--output" in a.option_strings for a in p._actions)}
    assert with_output - {"picture"} <= set(OUTPUT_COMMANDS)  # picture's --output is a PNG file: above


# ------------------------------------------------------------------ --domain-id
def _with_domain_id() -> list[str]:
    return sorted(name for name, p in subcommands().items()
                  if any("--domain-id" in a.option_strings for a in p._actions))


def test_the_graph_stages_take_a_domain_id():
    assert {"demo", "record", "walk", "ga"} <= set(_with_domain_id())


@pytest.mark.parametrize("command", _with_domain_id())
@pytest.mark.parametrize("value", ["-1", "102", "214", "232", "233", "1000", "forty-two"])
def test_a_domain_id_outside_the_safe_ranges_is_refused(command, value, capsys):
    with pytest.raises(SystemExit) as end:
        parser().parse_args([command, "--domain-id", value])
    assert end.value.code == 2
    why = "'forty-two' is not an integer" if value == "forty-two" else \
        f"{value} is not a usable ROS domain id: use 0-101 or 215-231"
    assert f"nao-cpg {command}: error: argument --domain-id: {why}" in capsys.readouterr().err


@pytest.mark.parametrize("command", _with_domain_id())
@pytest.mark.parametrize("value", [0, 101, 215, 231])
def test_a_domain_id_in_the_safe_ranges_is_taken(command, value):
    assert parser().parse_args([command, "--domain-id", str(value)]).domain_id == value


def test_the_help_says_which_domain_ids_are_taken():
    assert "0-101 or 215-231" in subcommands()["ga"].format_help()


# ------------------------------------------------------------------ GA settings
BAD_GA = [(["--population", "-3"], ["GaSettings.population", "got -3"]),
          (["--generations", "0"], ["GaSettings.generations"]),
          (["--episode-s", "0"], ["episode_s must be a number > 0"])]
BAD_GA_ONLY = [(["--max-learning-s", "-1"], ["max_learning_s must be a number > 0"]),
               (["--objective", "speed"], ["GaSettings.objective", "thesis"]),
               (["--workers", "0"], ["workers must be an integer >= 1"]),
               (["--validate-top", "-1"], ["validate_top must be an integer >= 0"]),
               (["--validate-s", "0"], ["validate_s must be a number > 0"])]


@pytest.mark.parametrize("command, args, words", [("ga", *bad) for bad in BAD_GA + BAD_GA_ONLY]
                         + [("demo", *bad) for bad in BAD_GA])
def test_a_bad_ga_setting_is_refused_before_any_process_starts(command, args, words, tmp_path):
    out = tmp_path / "out"
    refused(nao_cpg(command, "--output", str(out), *args), 2, *words)
    # no worker was started (their logs would be in ga/graph), no demo stage ran
    assert not (out / "ga" / "graph").exists()
    assert not (out / "nao_standing.png").exists() and not (out / "reference_walk").exists()


# ------------------------------------------------------------------ the steered walk
@pytest.mark.parametrize("args, words", [(["--course", "0.08,0.3"], ["course leg '0.08,0.3'", "vx,wz,seconds"]),
                                         (["--course", "0.08,0,5", "--vx", "0.1"], ["--course", "not", "both"]),
                                         (["--vx", "0.1", "--tuned"], ["--tuned"])])
def test_a_bad_course_is_refused_before_any_process_starts(args, words, tmp_path):
    out = tmp_path / "out"
    refused(nao_cpg("walk", "--output", str(out), *args), 2, *words)
    assert not (out / "graph_walk_course").exists()


# ------------------------------------------------------------------ the GA's checkpoint
def test_a_truncated_checkpoint_is_one_line_naming_it_and_exit_3(tmp_path):
    finished_run(tmp_path, population=4, generations=1, episode_s=5.0)
    ckpt = tmp_path / "ga" / "checkpoint.json"
    ckpt.write_text(ckpt.read_text()[:1000])
    refused(nao_cpg("ga", "--output", str(tmp_path), *SMALL_GA), 3, f"{ckpt} is unreadable")
    assert not (tmp_path / "ga" / "graph").exists()


def test_a_checkpoint_of_other_settings_is_exit_3_naming_the_difference(tmp_path):
    finished_run(tmp_path, population=4, generations=1, episode_s=5.0, seed=7)
    refused(nao_cpg("ga", "--output", str(tmp_path), *SMALL_GA), 3, "checkpoint.json was written with other settings",
            "seed: checkpoint 7 != asked 0")


def test_a_finished_run_says_plainly_it_cannot_be_shortened(tmp_path):
    finished_run(tmp_path, population=4, generations=3, episode_s=5.0)
    refused(nao_cpg("ga", "--output", str(tmp_path), *SMALL_GA), 3, "holds generation 3",
            "cannot be shortened; ask for 3 or more (more extends it)")


@pytest.mark.graph
def test_the_progress_shows_only_this_run(tmp_path):
    """A finished run, started again: its node log holds the earlier run's lines; none is shown as new."""
    run = finished_run(tmp_path, population=4, generations=1, episode_s=5.0)
    old = tmp_path / "ga" / "graph" / "ga_node.log"
    old.parent.mkdir(parents=True)
    old.write_text("[INFO] [1.0] [ga_node]: generation 0/1: cost best 9 (AN EARLIER RUN)\n")
    again = nao_cpg("ga", "--output", str(tmp_path), *SMALL_GA, "--workers", "1", timeout=180)
    assert again.returncode == 0, again.stdout + again.stderr
    assert "the run finished already (generation 1)" in again.stdout
    assert "AN EARLIER RUN" not in again.stdout and "generation 0/1" not in again.stdout, again.stdout
    assert json.loads((tmp_path / "ga" / "checkpoint.json").read_text())["settings"] == run.settings.to_dict()
