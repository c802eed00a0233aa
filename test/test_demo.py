"""The README's main job, `nao-cpg demo`, run as a user would: it exits 0, prints what it measured,
writes a bag that reads back, a learned CPG that loads and reproduces the gait, the CPG's walks,
a small GA run, figures, a GIF and a report whose numbers are the logs', and leaves no node process
behind. (A file of its own: the longest test, so ./run test starts it first in a process of its own.)"""
import csv
import json
import subprocess
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml
from matplotlib import image
from PIL import Image

from nao_cpg import bag, cpg
from nao_cpg.cpg.teach import teaching_signal
from nao_cpg.figures.gait import FIGURE_FILES
from nao_cpg.stages.push import survival_table
from nao_cpg.stages.report import write_report

from checks import NAO_CPG, TINY, check_walk_bag, node_processes_under

pytestmark = pytest.mark.graph


def test_demo_runs_the_pipeline_and_reports_what_it_measured(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([str(NAO_CPG), "demo", "--output", str(out), *TINY], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "no fall" in run.stdout and "steady cycles" in run.stdout, run.stdout
    # learn: the network it saved reproduces the recorded gait as learn.yaml says
    learned = yaml.safe_load((out / "learn.yaml").read_text())
    assert learned["bag"] == str(out / "reference_walk") and learned["stopped"] == "converged"
    assert learned["rms_legs_max"] <= 0.03 and learned["rms_arms_max"] <= 0.05
    assert learned["perturbation"]["recovered_s"] <= 2.0
    assert set(learned["rates"]) == {"default"}
    signal = teaching_signal(out / "reference_walk")
    rms = signal.reproduction_rms(cpg.load(out / "cpg.yaml"))
    assert max(rms) == pytest.approx(max(learned["rms"].values()), abs=1e-9)
    figures = [Path(f) for f in learned["figures"]]
    assert len(figures) == 4 + 2 and all(f.parent == out / "figures" for f in figures)
    summary = yaml.safe_load((out / "record.yaml").read_text())
    assert not summary["fallen"] and abs(summary["distance_m"] - 1.0) < 0.10 and summary["steady_cycles"] >= 8
    assert summary["steady_speed_m_s"] >= 0.08  # NAOqi: 0.095 m/s on the real robot
    states = bag.joint_states(out / "reference_walk")
    assert len(states.t) == summary["messages"]["/joint_states"] and set(bag.WALK_JOINTS) <= set(states.names)
    for png in [out / "nao_standing.png"] + [out / "figures" / f for f in FIGURE_FILES] + figures:
        pixels = image.imread(png)
        assert pixels.ndim == 3 and pixels.shape[0] > 100 and pixels.shape[1] > 100 and pixels.std() > 0.05, png
    # walk: the learned CPG walks by itself, and the bag says so
    for name, joints in (("walk", 18), ("walk_tuned", 10)):
        walked = yaml.safe_load((out / f"{name}.yaml").read_text())
        assert not walked["fell"] and walked["distance_m"] > 0.8 and len(walked["joints"]) == joints, walked
        check_walk_bag(SimpleNamespace(**dict(walked, bag=Path(walked["bag"]))), walked["joints"])
    # ga: a small run whose log, checkpoint and best params agree
    checkpoint = json.loads((out / "ga" / "checkpoint.json").read_text())
    rows = list(csv.DictReader((out / "ga" / "individuals.csv").open()))
    assert checkpoint["done"] and len(rows) == 4 * 2
    best = min(rows, key=lambda r: float(r["cost"]))
    # the best two by the run's cost walked 20 s again; best.yaml holds the farther that did not fall
    walked = list(csv.DictReader((out / "ga" / "validation.csv").open()))
    genes = ("epsilon", "eta", "gamma", "mu")
    assert len(walked) == 2 and all(float(r["episode_s"]) == 20.0 for r in walked)
    assert [float(walked[0][g]) for g in genes] == [float(best[g]) for g in genes]
    held = max([r for r in walked if r["fell"] == "0"] or walked, key=lambda r: float(r["distance_m"]))
    params = yaml.safe_load((out / "ga" / "best.yaml").read_text())["/**"]["ros__parameters"]
    assert all(params[g] == float(held[g]) for g in genes)
    # experiment 3 by CMA-ES, with the same budget: the walker's gait tuned, beside the thesis' GA
    walker = list(csv.DictReader((out / "cmaes_walker" / "individuals.csv").open()))
    assert len(walker) == 4 * 2 and all(r["evaluated"] == "1" for r in walker)
    walker_best = yaml.safe_load((out / "cmaes_walker" / "best.yaml").read_text())["/**"]["ros__parameters"]
    assert {"cadence", "sagittal", "balance_pitch", "body_tau"} <= set(walker_best)
    # report: its numbers are the logs', the GIF decodes and moves
    report = (out / "report.md").read_text()
    tuned = yaml.safe_load((out / "walk_tuned.yaml").read_text())
    assert f"| CPG walk distance | {tuned['distance_m']:.3f} m in 12.0 s (tuned CPG, no fall)" in report
    assert f"{min(h['best_cost'] for h in checkpoint['history']):.3f} = {float(best['distance_m']):.3f} m in 5 s " \
           "episodes" in report and "| GA wall time | " in report
    terrain = yaml.safe_load((out / "terrain.yaml").read_text())
    assert terrain["results"]["reference"]["flat"]["rate"] == 1.0 and terrain["results"]["cpg"]["flat"]["rate"] == 1.0
    push = yaml.safe_load((out / "push.yaml").read_text())
    rates = {d: [lv["rate"] for lv in push["results"][d]] for d in push["directions"]}
    assert all(r[-1] == 0.0 for r in rates.values()), rates  # 4 N·s throws it over (test_push: 1 N·s does not)
    assert survival_table(push) in report and "50 % survival at: forward" in report
    assert "| flat | 100 % (1/1) | 100 % (1/1) | - |" in report and "## Pushes during the CPG walk" in report
    assert "## CMA-ES, the walker's gait" in report and (out / "cmaes_walker" / "validation.csv").exists()
    assert report.count("Validated: the best 2 by the run's cost walked 20 s each on flat ground") == 2
    gif = Image.open(out / "cpg_walk.gif")
    assert gif.n_frames > 90 and gif.size == (320, 240)
    assert node_processes_under(out) == ""
    # the folder moved elsewhere still reports every figure
    def figure_links(text: str) -> int:
        return text.count("](figures/") + text.count("](ga/") + text.count("](cmaes_walker/")
    moved = out.rename(tmp_path / "moved")
    assert figure_links(report) >= 6 + 4 + 2 + 2
    assert figure_links(write_report(moved, gif=False, log=print).path.read_text()) == figure_links(report)
