"""The GA library (nao_cpg.ga) on a cheap synthetic episode: finds a known optimum, seeded
reproducibility, caching, resume after an interruption, plain-data output, settings and objective
validation. No rclpy, no simulator."""
from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import pytest
import yaml

from nao_cpg import ga
from nao_cpg.ga import EXPERIMENTS, OBJECTIVES, EpisodeResult, GaSettings, cost_of, run_ga

OPT = {"epsilon": 0.3, "eta": 0.6}


def synthetic(batch):
    """Deterministic: distance 1.5 m at the optimum, falls below 0.2 m."""
    out = []
    for g in batch:
        d = 1.5 - (g["epsilon"] - OPT["epsilon"]) ** 2 - (g["eta"] - OPT["eta"]) ** 2 - sum(
            (g[k] - 1.0) ** 2 for k in ("gamma", "mu") if k in g)
        d = max(d, 0.0)
        out.append(EpisodeResult(distance_m=d, forward_m=d, fell=d < 0.2, duration_s=10.0,
                                 worker=f"w{len(out) % 2}"))
    return out


class Counting:
    def __init__(self, fail_on_call: int | None = None, error: type[BaseException] = RuntimeError):
        self.calls, self.seen, self.fail_on_call, self.error = 0, [], fail_on_call, error

    def __call__(self, batch):
        self.calls += 1
        if self.fail_on_call is not None and self.calls == self.fail_on_call:
            raise self.error("killed in the generation in flight")
        self.seen.extend(tuple(g.values()) for g in batch)
        return synthetic(batch)


def rows(out: Path):
    """individuals.csv without the wall times (which are measured, not computed)."""
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in ga.read_individuals(out)]


def quiet(_msg):
    pass


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    out = tmp_path_factory.mktemp("straight")
    ev = Counting()
    return run_ga(EXPERIMENTS[1], ev, out, log=quiet), out, ev


# ------------------------------------------------------------------------------ the GA
def test_finds_the_optimum_with_the_thesis_settings(straight):
    res, out, ev = straight
    s = EXPERIMENTS[1]
    assert (s.population, s.generations, s.crossover, s.mutation, s.keep_elitism) == (30, 20, 0.9, 0.2, 3)
    print(f"\nbest {res.best_genes}, cost {res.best_cost:.5f}, {res.evaluations} episodes "
          f"({ev.calls} evaluate calls) for {s.population * (s.generations + 1)} population slots")
    assert abs(res.best_genes["epsilon"] - 0.3) < 0.05 and abs(res.best_genes["eta"] - 0.6) < 0.05
    assert res.best_result.distance_m > 1.497
    assert res.best_cost == pytest.approx(1 / (res.best_result.distance_m + 0.01))
    # best per generation never worsens (elitism) and the history has generations 0..20
    best = [h.best_cost for h in res.history]
    assert [h.generation for h in res.history] == list(range(21))
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))
    assert best[-1] < best[0]


def test_experiment_2_four_genes_and_nudge_mutation(tmp_path):
    s = dataclasses.replace(EXPERIMENTS[2], generations=15, seed=3)
    assert s.genes == ("epsilon", "eta", "gamma", "mu") and s.gene_ranges[2:] == ((0.001, 2.0), (0.001, 2.0))
    for kind in ("redraw", "nudge"):
        res = run_ga(dataclasses.replace(s, mutation_kind=kind), synthetic, tmp_path / kind, log=quiet)
        g = res.best_genes
        assert all(lo <= g[n] <= hi for n, (lo, hi) in zip(s.genes, s.gene_ranges))
        assert res.best_result.distance_m > 1.4, (kind, g)


def test_caching_no_individual_is_evaluated_twice(straight):
    res, out, ev = straight
    assert len(ev.seen) == len(set(ev.seen)) == res.evaluations
    r = ga.read_individuals(out)
    assert len(r) == 30 * 21
    ran = [x for x in r if x["evaluated"] == "1"]
    assert len(ran) == res.evaluations  # each episode shows once, where it ran
    assert all(x["wall_s"] != "" and x["worker"] in ("w0", "w1") for x in ran)
    # elites: the 3 first members of each later generation were in the generation before, not rerun
    by_gen = {}
    for x in r:
        by_gen.setdefault(int(x["generation"]), []).append(x)
    for g in range(1, 21):
        prev = {(x["epsilon"], x["eta"]) for x in by_gen[g - 1]}
        assert all((x["epsilon"], x["eta"]) in prev and x["evaluated"] == "0" for x in by_gen[g][:3])


def test_same_seed_same_run_other_seed_other_run(straight, tmp_path):
    res, out, _ = straight
    again = run_ga(EXPERIMENTS[1], synthetic, tmp_path / "again", log=quiet)
    assert rows(tmp_path / "again") == rows(out)
    assert again.best_genes == res.best_genes and again.best_cost == res.best_cost
    assert (tmp_path / "again" / "best.yaml").read_text() == (out / "best.yaml").read_text()
    other = run_ga(dataclasses.replace(EXPERIMENTS[1], seed=1), synthetic, tmp_path / "other", log=quiet)
    assert rows(tmp_path / "other") != rows(out) and other.best_genes != res.best_genes


@pytest.mark.parametrize("fail_on_call, error", [(1, KeyboardInterrupt), (6, RuntimeError), (15, KeyboardInterrupt)])
def test_resume_after_an_interruption_equals_the_straight_run(straight, tmp_path, fail_on_call, error):
    res, out, _ = straight
    ev = Counting(fail_on_call, error)
    with pytest.raises(error):
        run_ga(EXPERIMENTS[1], ev, tmp_path, log=quiet)
    done = json.loads((tmp_path / "checkpoint.json").read_text())["generation"] if fail_on_call > 1 else None
    if done is not None:
        # every generation of this run has new individuals, so call k evaluates generation k - 1;
        # the checkpoint is the generation before the one in flight
        assert done == fail_on_call - 2
        # a kill between the CSV append and the checkpoint leaves rows of a newer generation: dropped
        with open(tmp_path / "individuals.csv", "a") as f:
            f.write(f"{done + 1},0,0.5,0.5,1.0,0,1.0,-1.0,1,,0.1\n")
    log = []
    ev2 = Counting()
    resumed = run_ga(EXPERIMENTS[1], ev2, tmp_path, log=log.append)
    assert rows(tmp_path) == rows(out)
    assert resumed.best_genes == res.best_genes and resumed.best_cost == res.best_cost
    assert resumed.evaluations == res.evaluations
    assert not set(ev2.seen) & set(ev.seen)  # nothing evaluated before the kill is run again
    if done is not None:
        assert "resuming after generation" in log[0]
    # a finished run is re-reported, not re-run
    ev3 = Counting()
    again = run_ga(EXPERIMENTS[1], ev3, tmp_path, log=quiet)
    assert ev3.calls == 0 and again.best_genes == res.best_genes


def test_resume_with_other_settings_names_the_difference(straight, tmp_path):
    _, out, _ = straight
    with pytest.raises(KeyboardInterrupt):
        run_ga(EXPERIMENTS[1], Counting(3, KeyboardInterrupt), tmp_path, log=quiet)
    with pytest.raises(ga.CheckpointError, match=r"seed: checkpoint 0 != asked 7"):
        run_ga(dataclasses.replace(EXPERIMENTS[1], seed=7), synthetic, tmp_path, log=quiet)


def test_resume_with_other_episode_conditions_names_the_difference(tmp_path):
    # the results are cached by genes: 10 s episodes must not stand in for 20 s ones
    with pytest.raises(KeyboardInterrupt):
        run_ga(EXPERIMENTS[1], Counting(3, KeyboardInterrupt), tmp_path, log=quiet, fixed={"joints": ["LHipPitch"]},
               conditions={"episode_s": 10.0})
    assert json.loads((tmp_path / "checkpoint.json").read_text())["conditions"] == \
        {"joints": ["LHipPitch"], "episode_s": 10.0}
    with pytest.raises(ValueError, match=r"episode_s: checkpoint 10.0 != asked 20.0"):
        run_ga(EXPERIMENTS[1], synthetic, tmp_path, log=quiet, fixed={"joints": ["LHipPitch"]},
               conditions={"episode_s": 20.0})
    run_ga(EXPERIMENTS[1], synthetic, tmp_path, log=quiet, fixed={"joints": ["LHipPitch"]},
           conditions={"episode_s": 10.0})  # the same conditions resume


def test_a_finished_run_extended_with_more_generations_equals_the_longer_straight_run(tmp_path):
    short, long_ = (dataclasses.replace(EXPERIMENTS[1], population=8, generations=n) for n in (2, 5))
    run_ga(long_, synthetic, tmp_path / "straight", log=quiet)
    run_ga(short, synthetic, tmp_path / "extended", log=quiet)
    log, ev = [], Counting()
    extended = run_ga(long_, ev, tmp_path / "extended", log=log.append)
    assert "extending the finished run from generation 2 to 5" in log[0]
    assert rows(tmp_path / "extended") == rows(tmp_path / "straight")
    assert json.loads((tmp_path / "extended" / "checkpoint.json").read_text())["settings"]["generations"] == 5
    assert extended.best_genes == run_ga(long_, Counting(), tmp_path / "straight", log=quiet).best_genes
    # and it cannot be shortened: the reason says how many generations it holds
    with pytest.raises(ga.CheckpointError,
                       match=r"checkpoint.json holds generation 5, more than the generations asked \(3\)"):
        run_ga(dataclasses.replace(long_, generations=3), synthetic, tmp_path / "extended", log=quiet)


@pytest.mark.parametrize("damage", ["truncated", "empty", "not_an_object", "no_history", "bad_log_row"])
def test_a_damaged_checkpoint_is_one_reason_naming_the_file(straight, tmp_path, damage):
    import shutil
    _, done, _ = straight
    out = tmp_path / "out"
    shutil.copytree(done, out)
    ckpt = out / "checkpoint.json"
    text = ckpt.read_text()
    if damage == "truncated":
        ckpt.write_text(text[: len(text) // 2])  # a full disk, or a copy cut short
    elif damage == "empty":
        ckpt.write_text("")
    elif damage == "not_an_object":
        ckpt.write_text("[1, 2]\n")
    elif damage == "no_history":
        ckpt.write_text(json.dumps({k: v for k, v in json.loads(text).items() if k != "history"}))
    else:
        with open(out / "individuals.csv", "a") as f:
            f.write("garbage,row\n")
        doc = json.loads(text)
        doc.update(generation=doc["generation"] - 1, done=False)  # a resume reads the log
        ckpt.write_text(json.dumps(doc))
    damaged = ckpt.read_text()
    with pytest.raises(ga.CheckpointError) as err:
        run_ga(EXPERIMENTS[1], synthetic, out, log=quiet)
    last_line = len((out / "individuals.csv").read_text().splitlines())
    named = out / (f"individuals.csv line {last_line}" if damage == "bad_log_row" else "checkpoint.json")
    assert str(named) in str(err.value) and "\n" not in str(err.value)
    assert ckpt.read_text() == damaged  # left as it was, for the user to look at


# ------------------------------------------------------------------------------ the run's parameters
def test_ga_run_is_the_one_check_of_the_run_parameters():
    run = ga.ga_run({"experiment": 2, "population": 6, "episode_s": 10})
    assert run.settings == dataclasses.replace(EXPERIMENTS[2], population=6) and run.episode_s == 10.0
    assert run.conditions == {"joints": list(ga.params.DEFAULTS["joints"]), "max_learning_s": 150.0,
                              "episode_s": 10.0}
    custom = ga.ga_run({"experiment": 0, "genes": ["tau"], "gene_ranges": [0.1, 2.0]})
    assert custom.settings.genes == ("tau",) and custom.settings.gene_ranges == ((0.1, 2.0),)


def test_experiment_3_tunes_the_walker_inputs_and_reflex_over_the_ranges_it_walked():
    from nao_cpg.cpg.drive import Drive
    from nao_cpg.cpg.walker import STEERED
    from nao_cpg.ga.episode import walker_inputs
    run = ga.ga_run({"experiment": 3, "optimizer": "cmaes"})
    assert run.settings.genes == ("cadence", "sagittal", "lateral", "lean_rad", "width_rad", "balance_pitch")
    assert run.settings.optimizer == "cmaes"
    # every gene's range is one its input accepts; the neutral walker (the learned gait) lies inside
    for gene, (lo, hi) in zip(run.settings.genes, run.settings.gene_ranges):
        neutral = getattr(Drive(), gene, STEERED.balance_pitch)
        assert lo < neutral < hi, gene
    # its episodes walk with the studies' body rhythm and heading hold, planning no look-ahead
    assert {k: run.fixed[k] for k in ("body_tau", "heading_kp", "lookahead_s")} == \
        {"body_tau": STEERED.body_tau, "heading_kp": STEERED.heading_kp, "lookahead_s": 0.0}
    drive, feedback = walker_inputs(dict(zip(run.settings.genes, (1.2, 0.9, 1.0, -0.05, 0.02, 0.04))), run.fixed)
    assert drive == Drive(cadence=1.2, sagittal=0.9, lean_rad=-0.05, width_rad=0.02)
    assert feedback == dataclasses.replace(STEERED, balance_pitch=0.04)
    with pytest.raises(ValueError, match="cadence"):
        walker_inputs({"cadence": 3.0})
    # the studies' walker gait: STEERED at the learned gait, or a tuned walker's best.yaml over STEERED
    from nao_cpg.ga.episode import study_walker
    assert study_walker(None) == (STEERED, None)
    best = {"joints": ["LHipPitch"], "max_learning_s": 150.0, "lookahead_s": 0.0, "cadence": 1.3, "balance_pitch": 0.02}
    assert study_walker(best) == (dataclasses.replace(STEERED, balance_pitch=0.02), Drive(cadence=1.3))


@pytest.mark.parametrize("values, match", [
    ({"population": -3}, r"GaSettings\.population: needs an integer >= 2 \(got -3\)"),
    ({"experiment": 4}, "experiment must be 0, 1, 2 or 3, got 4"),
    ({"optimizer": "pso"}, r"GaSettings\.optimizer: valid: ga, cmaes"),
    ({"experiment": 0, "genes": ["tau"], "gene_ranges": [0.1]}, "gene_ranges must hold 2 values per gene"),
    ({"episode_s": 0.0}, "episode_s must be a number > 0, got 0.0"),
    ({"max_learning_s": math.nan}, "max_learning_s must be a number > 0"),
    ({"joints": []}, "joints must name one or more joints"),
    ({"objective": "speed"}, r"GaSettings\.objective"),
    ({"popsize": 3}, r"unknown GA parameters \['popsize'\]"),
])
def test_ga_run_refuses_a_bad_parameter_by_name(values, match):
    with pytest.raises(ValueError, match=match):
        ga.ga_run(values)


# ------------------------------------------------------------------------------ output files
def test_output_is_plain_data_never_pickles(straight):
    res, out, _ = straight
    assert sorted(p.name for p in out.iterdir()) == ["best.yaml", "checkpoint.json", "fitness.png", "individuals.csv"]
    for p in out.iterdir():
        assert not p.read_bytes().startswith(b"\x80"), p  # pickle protocol 2+ header
    ckpt = json.loads((out / "checkpoint.json").read_text())
    assert ckpt["generation"] == 20 and ckpt["done"] and len(ckpt["population"]) == 30
    assert ckpt["settings"] == EXPERIMENTS[1].to_dict()
    assert len(ckpt["evaluated"]) == res.evaluations
    best = yaml.safe_load((out / "best.yaml").read_text())
    assert best == {"/**": {"ros__parameters": res.best_genes}}
    with open(out / "individuals.csv", newline="") as f:
        header = next(csv.reader(f))
    assert header == ["generation", "individual", "epsilon", "eta", "distance_m", "fell", "cost", "fitness",
                      "evaluated", "worker", "wall_s"]
    assert (out / "fitness.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # genes round-trip exactly through the text files
    r0 = ga.read_individuals(out)[-30:]
    assert [[float(x["epsilon"]), float(x["eta"])] for x in r0] == ckpt["population"]


def test_progress_line_per_generation_with_eta(tmp_path):
    log = []
    run_ga(dataclasses.replace(EXPERIMENTS[1], generations=3), synthetic, tmp_path, log=log.append)
    assert len(log) == 4 and all("ETA" in line for line in log)
    assert log[0].startswith("generation 0/3") and log[-1].startswith("generation 3/3")


# ------------------------------------------------------------------------------ settings, objectives
@pytest.mark.parametrize("field, value", [
    ("population", 1), ("generations", 0), ("crossover", 1.5), ("mutation", -0.1), ("elitism", 1.0),
    ("elitism", 0.99), ("seed", -1), ("seed", 2**32), ("objective", "speed"), ("mutation_kind", "gauss"),
    ("gene_ranges", ((0.5, 0.1), (0.0, 1.0))), ("gene_ranges", ((0.0, 1.0),)), ("genes", ("a", "a")),
    ("gene_ranges", ((0.0, math.inf), (0.0, 1.0))), ("population", 2.5), ("parents", 1),
    ("optimizer", "pso"), ("cmaes_sigma", 0.0), ("cmaes_sigma", 1.5),
])
def test_bad_settings_name_the_field(field, value):
    with pytest.raises(ValueError, match=rf"GaSettings\.{field}"):
        dataclasses.replace(EXPERIMENTS[1], **{field: value})


def test_settings_round_trip_and_elitism():
    s = EXPERIMENTS[2]
    assert GaSettings.from_dict(json.loads(json.dumps(s.to_dict()))) == s
    assert s.keep_elitism == 3 and s.num_parents_mating == 15
    with pytest.raises(ValueError, match="unknown fields"):
        GaSettings.from_dict({**s.to_dict(), "popsize": 3})


def test_unknown_objective_lists_the_valid_names():
    with pytest.raises(ValueError, match="cop_margin.*distance_fall_penalty.*heading.*thesis"):
        ga.get_objective("speed")
    assert set(OBJECTIVES) == {"thesis", "distance_fall_penalty", "cop_margin", "heading", "robust_worst",
                               "robust_mean"}


def test_objective_orderings():
    def r(**kw):
        return EpisodeResult(**{"distance_m": 1.0, "cop_margin_m": 0.02, **kw})

    for name in set(OBJECTIVES) - set(ga.objectives.ROBUST):  # more distance -> lower cost (robust: below)
        costs = [cost_of(name, r(distance_m=d))[0] for d in (0.0, 0.1, 0.5, 1.0, 2.0)]
        assert costs == sorted(costs, reverse=True) and len(set(costs)) == 5, name
        value, terms = cost_of(name, r())
        assert isinstance(terms, dict) and terms["distance_m"] == 1.0
    assert cost_of("thesis", r(distance_m=0.0))[0] == pytest.approx(100.0)
    assert cost_of("thesis", r(fell=True))[0] == cost_of("thesis", r())[0]  # the thesis ignores falls
    for name in ("distance_fall_penalty", "cop_margin", "heading"):
        assert cost_of(name, r(fell=True))[0] > cost_of(name, r())[0], name
        assert cost_of(name, r(fell=True))[1]["fall_penalty_m"] > 0
    assert cost_of("cop_margin", r(cop_margin_m=0.03))[0] < cost_of("cop_margin", r(cop_margin_m=0.01))[0]
    assert cost_of("cop_margin", r(cop_margin_m=-0.01))[0] > cost_of("cop_margin", r(cop_margin_m=0.0))[0]
    with pytest.raises(ValueError, match="cop_margin_m"):
        cost_of("cop_margin", r(cop_margin_m=None))
    assert cost_of("heading", r(heading_change_rad=0.5))[0] > cost_of("heading", r())[0]
    assert cost_of("heading", r(heading_change_rad=-0.5))[0] == cost_of("heading", r(heading_change_rad=0.5))[0]
    assert cost_of("distance_fall_penalty", r(distance_m=math.nan))[0] == math.inf


def test_evaluate_must_return_one_result_per_individual(tmp_path):
    with pytest.raises(ValueError, match="returned 1 results for 30"):
        run_ga(EXPERIMENTS[1], lambda batch: synthetic(batch[:1]), tmp_path, log=quiet)


def test_a_diverged_episode_is_the_worst_and_survives_a_resume(tmp_path):
    def diverging(batch):
        out = synthetic(batch)
        return [dataclasses.replace(r, distance_m=math.nan) if g["epsilon"] > 0.9 else r for g, r in zip(batch, out)]

    calls = []

    def killed_in_call_3(batch):
        calls.append(1)
        if len(calls) == 3:
            raise RuntimeError("killed")
        return diverging(batch)

    s = dataclasses.replace(EXPERIMENTS[1], generations=4, objective="distance_fall_penalty")
    res = run_ga(s, diverging, tmp_path / "straight", log=quiet)
    assert any(r["cost"] == "inf" for r in ga.read_individuals(tmp_path / "straight"))
    assert res.best_result.distance_m > 1.4
    with pytest.raises(RuntimeError):
        run_ga(s, killed_in_call_3, tmp_path / "resumed", log=quiet)
    assert "Infinity" in (tmp_path / "resumed" / "checkpoint.json").read_text()
    resumed = run_ga(s, diverging, tmp_path / "resumed", log=quiet)
    assert rows(tmp_path / "resumed") == rows(tmp_path / "straight") and resumed.best_genes == res.best_genes


def test_the_in_process_episode_walks_and_reports_a_divergence(sim):
    from nao_cpg import model
    from nao_cpg.cpg.teach import teaching_signal
    from nao_cpg.ga.episode import run_episode
    from nao_cpg.files import package_file

    signal = teaching_signal(package_file("data/reference_walk"), model.LEG_JOINTS)
    r = run_episode(sim, signal, {"epsilon": 0.9, "eta": 0.5}, episode_s=4.0, max_learning_s=40.0)
    bad = run_episode(sim, signal, {"epsilon": 1000.0, "eta": 1000.0}, episode_s=4.0, max_learning_s=40.0)
    assert not r.fell and r.duration_s == pytest.approx(4.0) and 0.1 < r.distance_m < 0.5 and r.forward_m > 0.1
    assert r.cop_margin_m is not None and -0.01 < r.cop_margin_m < 0.1
    assert math.isnan(bad.distance_m) and "diverged" in bad.extra["failed"]
    assert cost_of("thesis", bad)[0] == math.inf


def test_experiment_3s_episode_walks_the_network_learned_once_with_the_genes(sim):
    from nao_cpg import cpg, model
    from nao_cpg.cpg.teach import teaching_signal
    from nao_cpg.files import package_file
    from nao_cpg.ga.episode import run_walker_episode

    s = teaching_signal(package_file("data/reference_walk"), model.LEG_JOINTS)
    net, _ = cpg.learn(s.t, s.q, fundamental_hz=s.fundamental_hz, joints=s.joints, stop=cpg.StopRule(max_time_s=60.0))
    fixed = ga.ga_run({"experiment": 3}).fixed
    learned = {"cadence": 1.0, "sagittal": 1.0, "lateral": 1.0, "lean_rad": 0.0, "width_rad": 0.0,
               "balance_pitch": 0.05}
    walks = [run_walker_episode(sim, net, genes, 8.0, fixed)
             for genes in (learned, learned, {**learned, "sagittal": 0.3})]
    assert walks[0] == dataclasses.replace(walks[1], wall_s=walks[0].wall_s)  # the same genes walk the same
    assert not walks[0].fell and walks[0].duration_s == pytest.approx(8.0) and walks[0].forward_m > 0.45
    assert not walks[2].fell and walks[2].forward_m < 0.5 * walks[0].forward_m  # a short swing walks less
    # under the robust objectives' conditions: the same sim, its ground rebuilt, the push on its tick
    from nao_cpg.ga.conditions import DEFAULT, run_conditions
    plain = run_walker_episode(sim, net, learned, 10.0, fixed)
    robust = [run_conditions(DEFAULT, lambda c: run_walker_episode(sim, net, learned, 10.0, fixed, c))
              for _ in range(2)]
    flat, pushed, uphill = (robust[0].extra["conditions"][n] for n in DEFAULT)
    assert robust[0] == dataclasses.replace(robust[1], wall_s=robust[0].wall_s)  # repeatable: cacheable
    assert flat == {"distance_m": plain.distance_m, "fell": False}  # after the incline, flat ground rebuilt
    assert pushed["fell"] and pushed["distance_m"] < flat["distance_m"]  # 2.5 N·s from the front, at 8 s
    assert not uphill["fell"] and uphill["distance_m"] != flat["distance_m"]
    assert sim.terrain.kind == "incline"  # left as the last condition had it; the next reset that wants flat rebuilds


# ------------------------------------------------------------------------------ CMA-ES beside it
CMAES = dataclasses.replace(EXPERIMENTS[1], optimizer="cmaes", population=8, generations=12)


def test_cmaes_finds_the_optimum_on_the_same_runner_log_and_outputs(tmp_path):
    ev = Counting()
    res = run_ga(CMAES, ev, tmp_path, log=quiet)
    assert abs(res.best_genes["epsilon"] - 0.3) < 0.03 and abs(res.best_genes["eta"] - 0.6) < 0.03
    assert [h.generation for h in res.history] == list(range(13))
    r = ga.read_individuals(tmp_path)
    assert len(r) == 8 * 13 == res.evaluations == len(set(ev.seen))  # one batch a generation, all new
    assert all(lo <= float(x[g]) <= hi for x in r for g, (lo, hi) in zip(CMAES.genes, CMAES.gene_ranges))
    assert res.history[-1].mean_cost < res.history[0].mean_cost  # the distribution closes in on the optimum
    best = yaml.safe_load((tmp_path / "best.yaml").read_text())["/**"]["ros__parameters"]
    assert best == res.best_genes and (tmp_path / "fitness.png").stat().st_size > 0


def test_cmaes_same_seed_same_run_and_a_resume_equals_the_straight_run(tmp_path):
    straight = run_ga(CMAES, synthetic, tmp_path / "straight", log=quiet)
    again = run_ga(CMAES, synthetic, tmp_path / "again", log=quiet)
    assert rows(tmp_path / "again") == rows(tmp_path / "straight") and again.best_genes == straight.best_genes
    run_ga(dataclasses.replace(CMAES, seed=1), synthetic, tmp_path / "other", log=quiet)
    assert rows(tmp_path / "other") != rows(tmp_path / "straight")
    ev = Counting(6, KeyboardInterrupt)
    with pytest.raises(KeyboardInterrupt):
        run_ga(CMAES, ev, tmp_path / "resumed", log=quiet)
    log, ev2 = [], Counting()
    resumed = run_ga(CMAES, ev2, tmp_path / "resumed", log=log.append)
    assert "resuming after generation 4/12" in log[0]
    assert rows(tmp_path / "resumed") == rows(tmp_path / "straight") and resumed.best_genes == straight.best_genes
    assert not set(ev2.seen) & set(ev.seen)  # the replay ran no episode again
    # the optimiser is part of what the results were got with
    with pytest.raises(ga.CheckpointError, match=r"optimizer: checkpoint 'cmaes' != asked 'ga'"):
        run_ga(dataclasses.replace(CMAES, optimizer="ga"), synthetic, tmp_path / "resumed", log=quiet)


def test_a_checkpoint_from_before_the_optimizer_setting_resumes_as_the_ga(straight, tmp_path):
    _, out, _ = straight
    for f in ("checkpoint.json", "individuals.csv", "best.yaml"):
        (tmp_path / f).write_bytes((out / f).read_bytes())
    ckpt = json.loads((tmp_path / "checkpoint.json").read_text())
    for k in ("optimizer", "cmaes_sigma"):
        del ckpt["settings"][k]
    (tmp_path / "checkpoint.json").write_text(json.dumps(ckpt))
    ev = Counting()
    assert run_ga(EXPERIMENTS[1], ev, tmp_path, log=quiet).best_genes == straight[0].best_genes and ev.calls == 0


# ------------------------------------------------------------------------------ the robust objectives
def _folded(**conditions):
    from nao_cpg.ga.conditions import fold
    return fold({name: EpisodeResult(distance_m=d, fell=fell, duration_s=20.0, wall_s=1.0)
                 for name, (d, fell) in conditions.items()})


def test_the_robust_objectives_score_the_worst_or_the_mean_condition_and_log_each():
    r = _folded(flat=(1.6, False), push_backward=(0.3, True), incline_up_6=(1.5, False))
    assert r.distance_m == pytest.approx((1.6 + 0.3 + 1.5) / 3) and r.fell and r.duration_s == 60.0
    worst, terms = cost_of("robust_worst", r)
    assert terms == {"flat_m": -1.6, "push_backward_m": pytest.approx(0.7), "incline_up_6_m": -1.5}
    assert worst == pytest.approx(0.7)  # the fall after the push decides
    assert cost_of("robust_mean", r)[0] == pytest.approx((-1.6 + 0.7 - 1.5) / 3)
    steady = _folded(flat=(1.2, False), push_backward=(1.0, False), incline_up_6=(1.1, False))
    assert cost_of("robust_worst", steady)[0] < worst  # a slower walk that stands is the better one
    with pytest.raises(ValueError, match="need the episode walked under the run's conditions"):
        cost_of("robust_worst", EpisodeResult(distance_m=1.0))
    diverged = _folded(flat=(math.nan, False), push_backward=(1.0, False))
    assert cost_of("robust_mean", diverged)[0] == math.inf


def test_a_robust_run_walks_its_conditions_and_keeps_them_in_the_checkpoint(tmp_path):
    from nao_cpg.ga.conditions import CONDITIONS, DEFAULT
    run = ga.ga_run({"experiment": 3, "objective": "robust_worst"})
    assert run.robust == DEFAULT == ("flat", "push_backward", "incline_up_6")
    assert CONDITIONS["push_backward"].push_force(0.0) == pytest.approx((-25.0, 0.0, 0.0))  # 2.5 N·s from the front
    assert CONDITIONS["incline_up_6"].sim_terrain.incline_deg == 6.0
    from nao_cpg.stages.terrain import TERRAINS
    for case in TERRAINS:  # a condition named after a ground of the terrain study is that ground
        if case.name in CONDITIONS:
            t = CONDITIONS[case.name].sim_terrain
            field = {"incline": "incline_deg", "step": "step_height_m", "rough": "rough_amplitude_m"}.get(case.kind)
            assert t.kind == case.kind and (field is None or getattr(t, field) == getattr(case, field))
    assert {"step_down_1cm", "incline_up_6", "incline_down_6"} <= set(CONDITIONS)
    # its validation walks flat ground (its grounds end a few metres on), a plain run's the sim as it is
    asked = []
    for r in (run, ga.ga_run({"experiment": 3})):
        r.validation(lambda batch, episode_s, robust: asked.append((episode_s, robust)) or []).walk([])
    assert asked == [(60.0, ("flat",)), (60.0, ())]
    assert ga.ga_run({"objective": "robust_mean", "conditions": ["rough", "flat"]}).robust == ("rough", "flat")
    for values, match in (({"conditions": ["flat"]}, "are the robust objectives'"),
                          ({"objective": "robust_worst", "conditions": ["flat", "flat"]}, "distinct names"),
                          ({"objective": "robust_worst", "conditions": ["lava"]}, "got \\['lava'\\]")):
        with pytest.raises(ValueError, match=match):
            ga.ga_run(values)
    walked = []

    def evaluate(batch):
        walked.extend(batch)
        return [_folded(flat=(1.5 - abs(g["cadence"] - 1.2), False), push_backward=(1.0, g["cadence"] > 1.3))
                for g in batch]
    s = dataclasses.replace(run.settings, population=4, generations=1)
    run_ga(s, evaluate, tmp_path, log=quiet, fixed=run.fixed, conditions=run.conditions)
    assert json.loads((tmp_path / "checkpoint.json").read_text())["conditions"]["robust"] == list(DEFAULT)
    with pytest.raises(ga.CheckpointError, match="robust"):  # another set of conditions is another run
        run_ga(s, evaluate, tmp_path, log=quiet, fixed=run.fixed, conditions={**run.conditions, "robust": ["flat"]})


# ------------------------------------------------------------------------------ validation
def long_walks(fragile: set, calls: list):
    """Episodes of ``episode_s``: the synthetic gait walks on at its speed; the genes in ``fragile``
    walk farther but fall at 80 % of the walk."""
    def walk(batch, episode_s):
        calls.append([tuple(g.values()) for g in batch])
        out = []
        for g, r in zip(batch, synthetic(batch)):
            falls = tuple(g.values()) in fragile
            out.append(EpisodeResult(distance_m=r.distance_m * episode_s / (5.0 if falls else 10.0), fell=falls,
                                     duration_s=0.8 * episode_s if falls else episode_s))
        return out
    return walk


def test_validation_walks_the_best_longer_and_best_yaml_gets_the_farthest_that_did_not_fall(straight, tmp_path):
    import shutil
    from nao_cpg.ga.validation import Validation
    res, out, _ = straight
    shutil.copytree(out, tmp_path, dirs_exist_ok=True)
    best_key = tuple(res.best_genes.values())
    calls: list = []
    walk = long_walks({best_key}, calls)
    ev = Counting()
    got = run_ga(EXPERIMENTS[1], ev, tmp_path, log=quiet, validation=Validation(lambda b: walk(b, 60.0), 5, 60.0))
    assert ev.calls == 0  # the finished run is not run again: only its best walk again
    assert len(calls) == 1 and len(calls[0]) == 5 and calls[0][0] == best_key  # one batch, best first
    assert [v.key for v in got.validation] == calls[0]
    assert got.validation[0].result.fell and got.validated is got.validation[1]  # the best by 20 s fell
    assert got.best_genes == dict(zip(("epsilon", "eta"), calls[0][1]))
    params = yaml.safe_load((tmp_path / "best.yaml").read_text())["/**"]["ros__parameters"]
    assert params == got.best_genes
    assert "# validated: 60 s walked" in (tmp_path / "best.yaml").read_text()
    with open(tmp_path / "validation.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert [int(r["fell"]) for r in table] == [1, 0, 0, 0, 0]
    assert all(float(r["episode_s"]) == 60.0 for r in table)
    assert float(table[1]["speed_m_s"]) == pytest.approx(got.validated.result.distance_m / 60.0, abs=1e-4)
    # re-reported: the walks are read back, not walked again; another length walks again
    again = run_ga(EXPERIMENTS[1], Counting(), tmp_path, log=quiet,
                   validation=Validation(lambda b: walk(b, 60.0), 5, 60.0))
    assert len(calls) == 1 and again.best_genes == got.best_genes
    run_ga(EXPERIMENTS[1], Counting(), tmp_path, log=quiet, validation=Validation(lambda b: walk(b, 30.0), 5, 30.0))
    assert len(calls) == 2


def test_when_every_validation_walk_falls_the_farthest_of_them_wins(straight, tmp_path):
    import shutil
    from nao_cpg.ga.validation import Validation, candidates
    res, out, _ = straight
    shutil.copytree(out, tmp_path, dirs_exist_ok=True)
    ckpt = json.loads((tmp_path / "checkpoint.json").read_text())
    cost = {tuple(e["genes"]): cost_of("thesis", EpisodeResult.from_dict(e["result"]))[0] for e in ckpt["evaluated"]}
    top = candidates(cost, 3)
    walk = long_walks(set(top), [])
    validation = Validation(lambda b: walk(b, 60.0), 3, 60.0)
    got = run_ga(EXPERIMENTS[1], Counting(), tmp_path, log=quiet, validation=validation)
    assert all(v.result.fell for v in got.validation)
    assert got.validated.key == max(top, key=lambda k: walk([dict(zip(("epsilon", "eta"), k))], 60.0)[0].distance_m)


@pytest.mark.parametrize("top, episode_s", [(0, 60.0), (True, 60.0), (2, 0.0), (2, float("nan"))])
def test_a_bad_validation_is_refused(top, episode_s):
    from nao_cpg.ga.validation import Validation
    with pytest.raises(ValueError, match="validation needs"):
        Validation(lambda b: [], top, episode_s)
