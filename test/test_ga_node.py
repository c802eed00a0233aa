"""ga_node over DDS with two real workers (each a lockstep sim_node and a cpg_node in its namespace),
as a user runs it: a small GA (population 4, 2 generations, 4 s episodes) writes its log, checkpoint,
best params file and plot; when a worker is killed mid-run the episode is retried on the other one
and the run completes; killed with SIGKILL and started again it resumes and ends where an
uninterrupted run ends (episodes are repeatable, so caching and retries are honest)."""
import csv
import json
import signal
import time

import pytest
import yaml
from matplotlib import image
from rcl_interfaces.srv import GetParameters

from nao_cpg.model import LEG_JOINTS
from nao_cpg.stages.ga import start_workers

pytestmark = pytest.mark.graph
SETTINGS = {"experiment": 1, "population": 4, "generations": 2, "episode_s": 4.0, "seed": 3,
            "max_learning_s": 40.0, "call_timeout_s": 20.0, "stall_s": 10.0, "validate_top": 0}
RUN_TIMEOUT = 400.0  # wall s


def _rows(out):
    with open(out / "individuals.csv", newline="") as f:
        return list(csv.DictReader(f))


def _wait(proc, timeout):
    try:
        return proc.wait(timeout)
    except Exception:
        pytest.fail(f"ga_node did not finish within {timeout} s")


def _wait_for(condition, timeout, what):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            pytest.fail(f"timed out waiting for {what}")
        time.sleep(0.2)


@pytest.fixture(scope="module")
def killed_worker_run(module_graph, tmp_path_factory, ros_node):
    """The GA on /w0 and /w1; /w1 is killed while it runs its first episode. (graph, output folder,
    exit code, the ~/progress messages this node heard)"""
    from diagnostic_msgs.msg import DiagnosticStatus

    graph = module_graph
    out = tmp_path_factory.mktemp("ga_run")
    from nao_cpg.client import Listener
    from nao_cpg.nodes.ga_node import PROGRESS_QOS
    progress = Listener(100)
    ros_node.subscribe(DiagnosticStatus, "ga_node/progress", progress, PROGRESS_QOS)
    names = start_workers(graph, 2, "", out)
    ga = graph.start("ga_node", params={**SETTINGS, "workers": names, "output_dir": str(out)}, log="ga_node_1")
    _wait_for(lambda: "walking with the CPG" in graph.log("w1_cpg_node") or ga.poll() is not None, 180.0,
              "an episode on /w1")
    for p in graph.procs:
        if p.args[-1] == "__ns:=/w1":
            p.send_signal(signal.SIGKILL)
    if not ros_node.spin_until(lambda: ga.poll() is not None, RUN_TIMEOUT):
        pytest.fail(f"ga_node did not finish within {RUN_TIMEOUT} s")
    # acknowledged before ga_node ended, but maybe not yet taken: the last generation's and the run's "done"
    ros_node.spin_until(lambda: sum(m.message.startswith("done") for m in progress.msgs) >= 2, 10.0)
    return graph, out, ga.returncode, list(progress.msgs)


def test_the_progress_topic_follows_the_run_to_its_end(killed_worker_run):
    """`ros2 topic echo /ga_node/progress`: a DiagnosticStatus after each generation and at the end,
    its values the log's (the best cost so far, the dropped worker)."""
    _, out, _, progress = killed_worker_run
    values = [{kv.key: kv.value for kv in m.values} for m in progress]
    assert [v["generation"] for v in values] == ["0", "1", "2", "2"], [m.message for m in progress]
    last = progress[-1]
    assert last.message.startswith("done: generation 2/2") and last.level == last.OK
    rows = _rows(out)
    assert float(values[-1]["best_cost"]) == pytest.approx(min(float(r["cost"]) for r in rows), rel=1e-3)
    assert values[-1]["dropped_workers"] == "/w1" and set(values[-1]) >= {"epsilon", "eta", "episodes", "eta_s"}


def test_the_run_completes_when_a_worker_dies_and_writes_its_outputs(killed_worker_run):
    graph, out, rc, _ = killed_worker_run
    log = graph.log("ga_node_1")
    assert rc == 0, log[-3000:]
    assert "worker /w1 dropped" in log and "dropped workers: ['/w1']" in log, log[-3000:]
    rows = _rows(out)
    assert [int(r["generation"]) for r in rows] == [g for g in range(3) for _ in range(4)]
    evaluated = [r for r in rows if r["evaluated"] == "1"]
    assert evaluated and all(r["worker"] in ("/w0", "/w1") for r in evaluated)
    # the episode /w1 was running when it died was retried on /w0: every individual got a real result
    assert all(float(r["distance_m"]) > 0.05 for r in rows), [r["distance_m"] for r in rows]
    for r in rows:
        assert 0.001 <= float(r["epsilon"]) <= 1 and 0.001 <= float(r["eta"]) <= 1
        assert float(r["cost"]) == pytest.approx(1 / (float(r["distance_m"]) + 0.01))
    checkpoint = json.loads((out / "checkpoint.json").read_text())
    assert checkpoint["generation"] == 2 and checkpoint["done"]
    best = yaml.safe_load((out / "best.yaml").read_text())["/**"]["ros__parameters"]
    best_row = min(rows, key=lambda r: float(r["cost"]))
    assert best == {"joints": list(LEG_JOINTS), "max_learning_s": SETTINGS["max_learning_s"],
                    "epsilon": float(best_row["epsilon"]), "eta": float(best_row["eta"])}
    pixels = image.imread(out / "fitness.png")
    assert pixels.shape[0] > 100 and pixels.std() > 0.05


def test_the_best_params_file_loads_into_cpg_node(killed_worker_run, ros):
    graph, out, _, _ = killed_worker_run
    graph.start("cpg_node", namespace="/check", params_file=out / "best.yaml", log="check_cpg_node")
    response = ros.call(GetParameters, "/check/cpg_node/get_parameters",
                        GetParameters.Request(names=["epsilon", "eta", "max_learning_s", "joints"]), timeout=60.0)
    best = yaml.safe_load((out / "best.yaml").read_text())["/**"]["ros__parameters"]
    eps, eta, budget, joints = response.values
    assert [eps.double_value, eta.double_value, budget.double_value] == [best["epsilon"], best["eta"],
                                                                          best["max_learning_s"]]
    assert list(joints.string_array_value) == list(LEG_JOINTS)


def test_killed_and_started_again_it_resumes_to_the_same_result(killed_worker_run, tmp_path):
    graph, first, _, _ = killed_worker_run
    out = tmp_path / "ga"
    params = {**SETTINGS, "workers": ["/w0"], "output_dir": str(out)}
    ga = graph.start("ga_node", params=params, log="ga_node_2")
    _wait_for(lambda: (out / "checkpoint.json").exists() or ga.poll() is not None, 180.0, "the first checkpoint")
    ga.send_signal(signal.SIGKILL)  # in generation 1, or later
    ga.wait(10)
    ga = graph.start("ga_node", params=params, log="ga_node_3")
    rc = _wait(ga, RUN_TIMEOUT)
    assert rc == 0, graph.log("ga_node_3")[-3000:]
    assert "resuming after generation" in graph.log("ga_node_3") or "finished already" in graph.log("ga_node_3")
    keys = ("generation", "individual", "epsilon", "eta", "distance_m", "fell", "cost")
    again = [{k: r[k] for k in keys} for r in _rows(out)]
    straight = [{k: r[k] for k in keys} for r in _rows(first)]
    assert again == straight  # same seed: the same individuals and the same distances, bit for bit


def _refusal(graph, params: dict, log: str) -> tuple[int, str]:
    proc = graph.start("ga_node", params={**SETTINGS, "workers": ["/nobody"], **params}, log=log)
    return _wait(proc, 60.0), graph.log(log)


def test_a_bad_setting_is_refused_with_the_message_nao_cpg_ga_gives(graph, tmp_path):
    """One check of the GA settings: ga_node's words are those `nao-cpg ga` refuses with at once."""
    from nao_cpg.stages import InputError
    from nao_cpg.stages.ga import prepare_ga
    rc, log = _refusal(graph, {"population": -3, "output_dir": str(tmp_path / "ga")}, "ga_node_bad")
    with pytest.raises(InputError) as cli:
        prepare_ga(tmp_path / "cli", population=-3)
    assert rc == 2 and f"[FATAL] bad parameter: {cli.value}" in log, log
    assert "GaSettings.population: needs an integer >= 2 (got -3)" in log


def test_a_truncated_checkpoint_is_one_line_naming_it_and_exit_3(graph, tmp_path):
    from test_bad_input import finished_run
    values = {k: v for k, v in SETTINGS.items() if k in ("experiment", "population", "generations", "episode_s",
                                                          "seed", "max_learning_s")}
    finished_run(tmp_path, **values)
    ckpt = tmp_path / "ga" / "checkpoint.json"
    ckpt.write_text(ckpt.read_text()[:1000])  # a full disk, or a copy cut short
    rc, log = _refusal(graph, {"output_dir": str(tmp_path / "ga")}, "ga_node_truncated")
    assert rc == 3, log
    assert f"[FATAL] cannot resume: {ckpt} is unreadable" in log and "Traceback" not in log, log


def test_experiment_3_by_cma_es_tunes_the_walker_learning_once_per_worker(module_graph, tmp_path, ros_node):
    """The walker's inputs and reflex gain as genes, CMA-ES as the optimiser, over ROS: each worker's
    cpg_node learns the network once and walks every episode with the genes it is given."""
    graph, out = module_graph, tmp_path / "cmaes"
    names = start_workers(graph, 1, "", tmp_path, prefix="e")
    values = {**SETTINGS, "experiment": 3, "optimizer": "cmaes", "generations": 1, "episode_s": 3.0,
              "validate_top": 2, "validate_s": 5.0}
    ga = graph.start("ga_node", params={**values, "workers": names, "output_dir": str(out)}, log="ga_node_e3")
    if not ros_node.spin_until(lambda: ga.poll() is not None, RUN_TIMEOUT):
        pytest.fail(f"ga_node did not finish within {RUN_TIMEOUT} s")
    assert ga.returncode == 0, graph.log("ga_node_e3")
    rows = _rows(out)
    genes = ("cadence", "sagittal", "lateral", "lean_rad", "width_rad", "balance_pitch")
    assert len(rows) == 8 and all(r["evaluated"] == "1" and r["worker"] == "/e0" for r in rows)
    assert len({tuple(r[g] for g in genes) for r in rows}) == 8  # CMA-ES samples: every one new
    assert len({r["distance_m"] for r in rows}) > 1  # the genes change the walk
    # the best two walked 5 s again; best.yaml holds the farther of those that did not fall
    with open(out / "validation.csv", newline="") as f:
        walked = list(csv.DictReader(f))
    by_cost = sorted(rows, key=lambda r: float(r["cost"]))
    assert [tuple(r[g] for g in genes) for r in walked] == [tuple(r[g] for g in genes) for r in by_cost[:2]]
    for long, short in zip(walked, by_cost):
        assert float(long["episode_s"]) == 5.0
        if long["fell"] == "0":  # 5 s of the same walk: farther than its 3 s
            assert float(long["duration_s"]) == pytest.approx(5.0, abs=0.011)
            assert float(long["distance_m"]) > float(short["distance_m"]), (long, short)
    best = max([r for r in walked if r["fell"] == "0"] or walked, key=lambda r: float(r["distance_m"]))
    params = yaml.safe_load((out / "best.yaml").read_text())["/**"]["ros__parameters"]
    assert all(params[g] == float(best[g]) for g in genes)
    assert (params["body_tau"], params["heading_kp"], params["lookahead_s"]) == (4.0, 1.0, 0.0)
    log = graph.log("e0_cpg_node")
    assert log.count("oscillators from") == 1 and log.count("already, with these parameters") == 9, log[-2000:]


def test_a_robust_episode_over_ros_walks_each_condition_on_its_worker_and_repeats(module_graph, tmp_path):
    """The robust objectives' episode over ROS: the worker's sim set to each condition's terrain (built
    at the reset) and pushed on the condition's tick (push, stamped ahead); the same genes twice give
    the same results, so they can be cached."""
    import dataclasses

    import rclpy

    from nao_cpg import ga
    from nao_cpg.ga.conditions import DEFAULT
    from nao_cpg.ga.params import untuned_genes
    from nao_cpg.nodes.episode import RosWorker

    graph = module_graph
    (name,) = start_workers(graph, 1, "", tmp_path, prefix="r")
    run = ga.ga_run({"experiment": 3, "objective": "robust_worst", "max_learning_s": 40.0})
    own = not rclpy.ok()
    if own:
        rclpy.init()
    worker = RosWorker(name, 20.0, 120.0, 10.0)
    try:
        first, again = (worker.episode(untuned_genes(3), 9.0, run.fixed, run.robust) for _ in range(2))
    finally:
        worker.close()
        if own:
            rclpy.shutdown()
    per = first.extra["conditions"]
    print({n: (round(c["distance_m"], 3), c["fell"]) for n, c in per.items()})
    assert tuple(per) == DEFAULT and first == dataclasses.replace(again, wall_s=first.wall_s)
    assert not per["flat"]["fell"] and not per["incline_up_6"]["fell"]
    assert per["push_backward"]["distance_m"] < per["flat"]["distance_m"]  # 2.5 N·s from the front at 8 s
    log = graph.log("r0_sim_node")
    assert log.count("terrain incline from this reset on") == 2 and log.count("terrain flat from this reset on") == 1
    assert log.count("push of 25.0 N for 0.1 s (2.50 N*s)") == 2, log[-3000:]
    cost, terms = ga.cost_of("robust_worst", first)
    assert cost == max(terms.values()) == -min(c["distance_m"] for c in per.values())
