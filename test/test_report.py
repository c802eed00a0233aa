"""nao-cpg report on a folder where stages did not run: it says which, and invents nothing."""
from nao_cpg.stages.report import write_report


def test_a_folder_without_stage_outputs_reports_them_as_not_run(tmp_path):
    r = write_report(tmp_path, log=lambda *_: None)
    text = r.path.read_text()
    assert r.missing == ["record", "learn", "walk", "ga", "walk --tuned", "terrain", "push"]
    assert r.headline == {} and r.gif is None
    assert "Not run (no output in this folder): record, learn, walk, ga, walk --tuned, terrain, push." in text
    assert "| CPG walk distance" not in text and "## The GA" not in text


def test_a_cma_es_run_beside_a_ga_run_of_the_same_genes_is_one_figure_of_both(tmp_path):
    import dataclasses

    from nao_cpg.figures.fitness import best_so_far
    from nao_cpg.ga import EXPERIMENTS, EpisodeResult, read_individuals, run_ga

    def bowl(batch):  # 1.5 m at epsilon 0.3, eta 0.6
        return [EpisodeResult(distance_m=1.5 - (g["epsilon"] - 0.3) ** 2 - (g["eta"] - 0.6) ** 2) for g in batch]
    for optimizer in ("ga", "cmaes"):
        run_ga(dataclasses.replace(EXPERIMENTS[1], population=6, generations=3, optimizer=optimizer), bowl,
               tmp_path / optimizer, log=lambda *_: None)
    text = write_report(tmp_path, gif=False, log=lambda *_: None).path.read_text()
    assert "## CMA-ES beside the GA" in text and "24 episodes" in text and "(`cmaes/best.yaml`)" in text
    assert "(figures/optimizers_cmaes.png)" in text and (tmp_path / "figures" / "optimizers_cmaes.png").stat().st_size
    episodes, best = best_so_far(read_individuals(tmp_path / "cmaes"))
    assert episodes == list(range(1, 25)) and best == sorted(best, reverse=True)  # the best so far never worsens
    assert "(cmaes/fitness.png)" in text and "(ga/fitness.png)" in text  # each run's own plot


def test_a_validated_run_says_how_its_best_walked_longer_and_which_one_best_yaml_holds(tmp_path):
    import dataclasses

    from nao_cpg.ga import EXPERIMENTS, EpisodeResult, run_ga
    from nao_cpg.ga.validation import Validation

    def bowl(batch):
        return [EpisodeResult(distance_m=1.5 - (g["epsilon"] - 0.3) ** 2 - (g["eta"] - 0.6) ** 2, duration_s=10.0)
                for g in batch]

    def longer(batch):  # the best by 10 s falls at 12 s of the 40
        near = [abs(g["epsilon"] - 0.3) + abs(g["eta"] - 0.6) for g in batch]
        return [EpisodeResult(distance_m=4 * r.distance_m, fell=d == min(near), duration_s=12.0 if d == min(near)
                              else 40.0) for r, d in zip(bowl(batch), near)]
    run_ga(dataclasses.replace(EXPERIMENTS[1], population=6, generations=3, optimizer="cmaes"), bowl,
           tmp_path / "cmaes", log=lambda *_: None, validation=Validation(longer, 3, 40.0))
    text = write_report(tmp_path, gif=False, log=lambda *_: None).path.read_text()
    assert "Validated: the best 3 by the run's cost walked 40 s each on flat ground (" in text
    assert ", fell at 12.0 s; " in text and "best.yaml holds number 2, the farthest that did not fall" in text
