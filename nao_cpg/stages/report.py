"""Stage ``report``: ``<output>/report.md`` from what the other stages measured, next to the thesis.

Reads whatever of these the output folder holds (a missing stage is named, not invented):
``record.yaml`` (nao-cpg record), ``learn.yaml`` (learn), ``walk.yaml`` / ``walk_tuned.yaml``
(walk), ``ga/checkpoint.json`` and ``ga/best.yaml`` (ga); renders the CPG walk's bag to
``cpg_walk.gif`` (pybullet's TinyRenderer) and links every figure the stages wrote. Every number of
ours comes from those files; the thesis' numbers are the constants below, with where they come from.
"""
from __future__ import annotations

import datetime
from dataclasses import dataclass, field
from pathlib import Path


from nao_cpg.files import read_yaml
from nao_cpg.ga import load_checkpoint, read_individuals
from nao_cpg.stages import StageError, output_folder, per_cell
from nao_cpg.stages.walk import read_params_file

#: The thesis' results (docs/architecture.md, "What the report compares with"; thesis ch. 5.2): the best evolved gait
#: walked about 0.71 m ("15 steps") for the objective 1/(walkDistance + 0.01) = 1.39; a 30 x 20 GA
#: run took 30 hours in C++ (5 days in Matlab); Webots ran at 0.6-0.7x real time.
THESIS = {"best_distance_m": 0.71, "best_cost": 1.39, "ga_wall_h": 30.0, "ga_size": "30 x 20",
          "sim_real_time_factor": "0.6-0.7"}

REPORT = "report.md"
GIF = "cpg_walk.gif"


@dataclass
class Report:
    path: Path
    headline: dict  # name -> (ours, thesis) as printed
    missing: list = field(default_factory=list)  # stages whose output was not there
    gif: Path | None = None


def _load_yaml(path: Path) -> dict | None:
    return read_yaml(path.read_text()) if path.exists() else None


def _rel(out: Path, p) -> str:
    p = Path(p)
    try:
        return str(p.resolve().relative_to(out.resolve()))
    except ValueError:
        return str(p)


def _find(out: Path, p) -> Path | None:
    """A figure a stage listed, by its name in this folder's figures/ or in the folder of this output
    it was written to (ga/, cmaes/, ...: the output may have been moved or copied since, or the stage
    ran from another working directory), else where the stage wrote it."""
    p = Path(p)
    for candidate in (out / "figures" / p.name, out / p.parent.name / p.name, p):
        if candidate.is_file():
            return candidate
    return None


def _half_survival(direction: str, impulse_ns: float | None, push: dict) -> str:
    """Where survival falls to 50 %: between two impulses, below the smallest, or past the largest."""
    levels = push["results"][direction]
    if impulse_ns is None:
        return f"{direction} > {levels[-1]['impulse_ns']:g} N·s (the largest tried)"
    if levels[0]["rate"] < 0.5:
        return f"{direction} ≤ {levels[0]['impulse_ns']:g} N·s (the smallest tried)"
    return f"{direction} {impulse_ns:.2f} N·s"


def _figures(out: Path, paths) -> list[str]:
    found = [_find(out, p) for p in paths if Path(p).suffix == ".png"]
    return [f"![{f.stem}]({_rel(out, f)})" for f in found if f is not None]


def _section(out: Path, title: str, text: str, figures=()) -> list[str]:
    return ["", f"## {title}", "", text, ""] + _figures(out, figures)


@dataclass
class StageOutputs:
    """What the stages left in the output folder ``out`` (None: that stage's file is not there)."""
    out: Path
    record: dict | None  # record.yaml
    learned: dict | None  # learn.yaml
    walks: dict  # "walk", "walk_tuned" -> walk.yaml, walk_tuned.yaml
    ckpt: dict | None  # ga/checkpoint.json
    best_params: dict | None  # ga/best.yaml's parameters

    @property
    def missing(self) -> list[str]:
        """The stages that left nothing, in the pipeline's order."""
        out = self.out
        missing = [what for what, v in (("record", self.record), ("learn", self.learned), ("walk", self.walks["walk"]),
                                        ("ga", self.ckpt), ("walk --tuned", self.walks["walk_tuned"])) if v is None]
        return missing + [what for what in ("terrain", "push") if not (out / f"{what}.yaml").exists()]


def read_outputs(out: Path) -> StageOutputs:
    """The record, learn, walk and GA outputs of ``out``; StageError for a checkpoint it cannot read."""
    record = _load_yaml(out / "record.yaml")
    learned = _load_yaml(out / "learn.yaml")
    walks = {name: _load_yaml(out / f"{name}.yaml") for name in ("walk", "walk_tuned")}
    try:
        ckpt = load_checkpoint(out / "ga")
    except ValueError as exc:
        raise StageError(str(exc)) from None
    best_params = read_params_file(out / "ga" / "best.yaml") if (out / "ga" / "best.yaml").exists() else None
    return StageOutputs(out, record, learned, walks, ckpt, best_params)


def _write_gif(out: Path, log) -> Path | None:
    """The tuned CPG walk's bag (else the untuned one's), if there is one, rendered to ``cpg_walk.gif``."""
    bag = out / "cpg_walk_tuned" if (out / "cpg_walk_tuned").exists() else out / "cpg_walk"
    if not (bag / "metadata.yaml").exists():
        return None
    from nao_cpg.figures.animation import write_gif
    gif_path = write_gif(bag, out / GIF)
    log(f"[report] {gif_path} from {bag}")
    return gif_path


def headline(outputs: StageOutputs) -> dict[str, tuple[str, str]]:
    """The report's first table: name -> (ours, the thesis'), as printed."""
    head: dict[str, tuple[str, str]] = {}
    walks, ckpt, out = outputs.walks, outputs.ckpt, outputs.out
    best_walk = walks["walk_tuned"] or walks["walk"]
    if best_walk is not None:
        which = "tuned" if walks["walk_tuned"] else "untuned"
        head["CPG walk distance"] = (
            f"{best_walk['distance_m']:.3f} m in {best_walk['walk_s']:.1f} s ({which} CPG"
            f"{', fell' if best_walk['fell'] else ', no fall'})",
            f"{THESIS['best_distance_m']} m (\"15 steps\")")
    if ckpt is not None:
        hist = ckpt["history"]
        best_cost = min(h["best_cost"] for h in hist)
        wall_s = sum(h["wall_s"] for h in hist)
        s = ckpt["settings"]
        episode_s = ckpt.get("conditions", {}).get("episode_s")
        rows = read_individuals(out / "ga") if (out / "ga" / "individuals.csv").exists() else []
        best_row = min(rows, key=lambda r: float(r["cost"]), default=None)
        best_d = f" = {float(best_row['distance_m']):.3f} m" if best_row else ""
        head[f"GA best cost ({s['objective']})"] = (
            f"{best_cost:.3f}{best_d}" + (f" in {episode_s:g} s episodes" if episode_s else ""),
            f"{THESIS['best_cost']} = {THESIS['best_distance_m']} m (1/(d + 0.01))")
        head["GA wall time"] = (
            f"{wall_s / 60:.1f} min for {s['population']} x {s['generations']} ({ckpt['evaluations']} episodes"
            f"{'' if ckpt['done'] else ', unfinished'})", f"{THESIS['ga_wall_h']:g} h for {THESIS['ga_size']}")
    return head


def _title_lines(out: Path, head: dict, missing: list[str], gif_path: Path | None) -> list[str]:
    lines = [f"# nao_cpg report: {out.resolve().name}", "",
             f"Written by `nao-cpg report` on {datetime.date.today().isoformat()} from the files in this folder; "
             "the thesis' numbers are its published results.", "",
             "| | ours | thesis |", "|---|---|---|"]
    lines += [f"| {k} | {a} | {b} |" for k, (a, b) in head.items()]
    if missing:
        lines += ["", "Not run (no output in this folder): " + ", ".join(missing) + "."]
    if gif_path is not None:
        lines += ["", f"![The CPG walk]({_rel(out, gif_path)})"]
    return lines


def _record_text(record: dict, out: Path) -> str:
    bag = _rel(out, record["bag"])
    return (f"moveTo({record['goal_x_m']:g}, 0, 0): {record['distance_m']:.3f} m forward, "
            f"{record['lateral_m']:+.3f} m sideways, heading {record['heading_deg']:+.1f} deg in "
            f"{record['walk_s']:.2f} s of sim time ({record['speed_m_s']:.3f} m/s; "
            f"{record['steady_speed_m_s']:.3f} m/s steady); gait period {record['period_s']:.3f} s, "
            f"{record['steady_cycles']} steady cycles; bag `{bag}`.")


def _learn_text(learned: dict, out: Path) -> str:
    joints, bag, model = len(learned["rms"]), _rel(out, learned["bag"]), _rel(out, learned["model"])
    source = f"`{bag}` ({learned['source']}, {learned['cycles']} cycles of {learned['period_s']:.3f} s)"
    return (f"{joints} joints from {source}: {learned['learning_s']:.0f} s of learning ({learned['stopped']}) in "
            f"{learned['wall_s']:.1f} s wall; reproduction RMS over 10 cycles <= {learned['rms_legs_max']:.4f} rad "
            f"(legs), <= {learned['rms_arms_max']:.4f} rad (arms); model `{model}`.")


def _stage_section(stage: str, title: str, text):
    """The section of a stage whose summary is ``StageOutputs.<stage>``: ``text(summary, out)`` and the
    summary's figures; nothing when the stage left no summary."""
    def section(o: StageOutputs) -> list[str]:
        summary = getattr(o, stage)
        return [] if summary is None else _section(o.out, title, text(summary, o.out), summary.get("figures", []))
    return section


def _walk_sections(o: StageOutputs) -> list[str]:
    lines = []
    for name, title in (("walk", "The learned CPG walks (thesis 5.1)"), ("walk_tuned", "The tuned CPG walks")):
        w = o.walks[name]
        if w is not None:
            lines += ["", f"## {title}", "",
                      f"{w['distance_m']:.3f} m ({w['forward_m']:+.3f} m forward, {w['lateral_m']:+.3f} m "
                      f"sideways, heading {w['heading_deg']:+.1f} deg) in {w['walk_s']:.1f} s of sim time, "
                      f"{'fell' if w['fell'] else 'no fall'}; {len(w['joints'])} joints driven."]
    return lines


def _ga_section(o: StageOutputs) -> list[str]:
    ckpt, out = o.ckpt, o.out
    if ckpt is None:
        return []
    s = ckpt["settings"]
    lines = ["", "## The GA (thesis 5.2)", "",
             f"Genes {', '.join(s['genes'])}; population {s['population']}, {s['generations']} generations, "
             f"seed {s['seed']}; {ckpt['evaluations']} episodes. Best, mean and worst cost per generation:", "",
             "| generation | best | mean | worst | new episodes | wall s |", "|---|---|---|---|---|---|"]
    lines += [f"| {h['generation']} | {h['best_cost']:.4f} | {h['mean_cost']:.4f} | {h['worst_cost']:.4f} | "
              f"{h['evaluated']} | {h['wall_s']:.1f} |" for h in ckpt["history"]]
    if o.best_params is not None:
        genes = o.best_params
        lines += ["", "Best: " + ", ".join(f"{g} {genes[g]:.4g}" for g in s["genes"] if g in genes)
                  + " (`ga/best.yaml`: `cpg_node --ros-args --params-file ga/best.yaml`)."
                  + _validation_text(out / "ga")]
    return lines + [""] + _figures(out, [out / "ga" / "fitness.png"])


def _validation_text(folder: Path) -> str:
    """What validation.csv says of a run's best genes walked longer (nao_cpg.ga.validation), or ""."""
    import csv

    from nao_cpg.ga.validation import FIELDS, VALIDATION
    try:
        with open(folder / VALIDATION, newline="") as f:
            rows = list(csv.DictReader(f))
        best = read_params_file(folder / "best.yaml")
        genes = [k for k in rows[0] if k != "rank" and k not in FIELDS]
        walks = "; ".join(f"{float(r['speed_m_s']):.3f} m/s" + (f", fell at {float(r['duration_s']):.1f} s"
                                                                 if r["fell"] == "1" else "") for r in rows)
        held = next(int(r["rank"]) + 1 for r in rows if all(float(r[g]) == best.get(g) for g in genes))
    except (OSError, KeyError, IndexError, ValueError, StopIteration):
        return ""
    return (f" Validated: the best {len(rows)} by the run's cost walked {float(rows[0]['episode_s']):g} s each "
            f"on flat ground "
            f"({walks}); best.yaml holds number {held}, the farthest that did not fall (`validation.csv`).")


#: run folders beside the thesis' ga/ (``nao_cpg.stages.ga.run_folder``): label, folder, the GA run of the
#: same genes it is drawn against
OTHER_RUNS = (("CMA-ES", "cmaes", "ga"), ("GA, the walker's gait", "ga_walker", None),
              ("CMA-ES, the walker's gait", "cmaes_walker", "ga_walker"))


def _checkpoint(folder: Path) -> dict | None:
    try:
        return load_checkpoint(folder)
    except ValueError:
        return None


def _optimizers_section(o: StageOutputs) -> list[str]:
    """The runs of ``nao-cpg ga`` besides the thesis' GA (CMA-ES, experiment 3), and, beside a GA run of
    the same genes, the best cost each reached against the episodes it ran."""
    from nao_cpg.figures.fitness import optimizers_figure
    out, lines = o.out, []
    for label, folder, against in OTHER_RUNS:
        ckpt = _checkpoint(out / folder)
        if ckpt is None:
            continue
        s = ckpt["settings"]
        best = min(ckpt["evaluated"], key=lambda e: _cost(s, e))  # a diverged episode costs inf
        text = (f"Genes {', '.join(s['genes'])}; population {s['population']}, {s['generations']} generations after "
                f"the first, seed {s['seed']}, objective {s['objective']}; {ckpt['evaluations']} episodes. "
                "Best by the run's cost: "
                + ", ".join(f"{g} {v:.4g}" for g, v in zip(s["genes"], best["genes"]))
                + f": {best['result']['distance_m']:.3f} m"
                + ("." + validated if (validated := _validation_text(out / folder)) else f" (`{folder}/best.yaml`)."))
        runs = {label.split(",")[0]: read_individuals(out / folder)}
        other = _checkpoint(out / against) if against else None
        if other is not None and (other["settings"]["genes"], other["settings"]["objective"]) == \
                (s["genes"], s["objective"]):
            runs = {"GA": read_individuals(out / against), **runs}
        figures = [optimizers_figure(runs, s["objective"], out / "figures" / f"optimizers_{folder}.png")]
        lines += _section(out, label + (" beside the GA" if len(runs) > 1 else ""), text,
                          figures + [out / folder / "fitness.png"])
    return lines


def _cost(settings: dict, evaluated: dict) -> float:
    from nao_cpg.ga import EpisodeResult, cost_of
    return cost_of(settings["objective"], EpisodeResult.from_dict(evaluated["result"]))[0]


def _terrain_section(o: StageOutputs) -> list[str]:
    out = o.out
    terrain = _load_yaml(out / "terrain.yaml")
    if terrain is None:
        return []
    from nao_cpg.stages.terrain import success_table
    return _section(out, "Terrain (thesis ch. 2, in simulation)",
                    f"Success = the torso 1 m ahead without a fall within {terrain['timeout_s']:g} s; "
                    f"{per_cell(terrain['trials'])} (seed {terrain['seed']}; where the step or incline "
                    f"begins varies per trial); CPG `{_rel(out, terrain['cpg_file'])}`.") + [success_table(terrain)]


def _push_section(o: StageOutputs) -> list[str]:
    out = o.out
    push = _load_yaml(out / "push.yaml")
    if push is None:
        return []
    from nao_cpg.stages.push import survival_table
    half = ", ".join(_half_survival(d, v, push) for d, v in push["half_survival_ns"].items())
    return _section(out, "Pushes during the CPG walk (the thesis' proposed perturbation test)",
                    f"A horizontal push of {push['push_s']:g} s on the torso, {per_cell(push['trials'])}, "
                    f"each at a random gait phase after {push['settle_s']:g} s of walking; survived = no fall "
                    f"within {push['observe_s']:g} s. 50 % survival at: {half}. CPG `{_rel(out, push['cpg_file'])}`.",
                    [push["figure"]] if push.get("figure") else []) + ["", survival_table(push)]


def _course_section(o: StageOutputs) -> list[str]:
    out = o.out
    walked = _load_yaml(out / "walk_course.yaml")
    if walked is None or not walked.get("course"):
        return []
    rows = [f"| {k} | {r['vx']:g} m/s, {r['wz']:+g} rad/s, {r['seconds']:g} s | {r['speed_m_s']:.3f} m/s | "
            f"{r['turned_deg']:+.1f} deg ({r['turn_rate']:+.3f} rad/s) |" for k, r in enumerate(walked["course"], 1)]
    return _section(out, "The steered CPG walker (cmd_vel)",
                    f"`nao-cpg walk --course`: cpg_node follows each leg's cmd_vel through the model's calibration "
                    f"(`{_rel(out, walked['model'])}`), with the body rhythm and the heading hold; "
                    f"{walked['distance_m']:.3f} m in {walked['walk_s']:.1f} s of sim time, "
                    f"{'fell' if walked['fell'] else 'no fall'}.",
                    [walked["figure"]] if walked.get("figure") else []) + [
        "", "| leg | cmd_vel | speed | turned |", "|---|---|---|---|", *rows]


#: The report's sections after its headline, in the pipeline's order: each returns its lines, none
#: for a stage that left nothing.
SECTIONS = (_stage_section("record", "The reference gait (thesis 4.1)", _record_text),
            _stage_section("learned", "The CPG learns the gait (thesis 5.1)", _learn_text),
            _walk_sections, _course_section, _ga_section, _optimizers_section, _terrain_section, _push_section)


def write_report(output: str | Path, gif: bool = True, log=print) -> Report:
    """Write ``<output>/report.md`` (see the module doc); returns what it put in the headline."""
    out = output_folder(output)
    outputs = read_outputs(out)
    missing = outputs.missing
    gif_path = _write_gif(out, log) if gif else None
    head = headline(outputs)
    lines = _title_lines(out, head, missing, gif_path)
    for section in SECTIONS:
        lines += section(outputs)
    path = out / REPORT
    path.write_text("\n".join(lines) + "\n")
    return Report(path, head, missing, gif_path)
