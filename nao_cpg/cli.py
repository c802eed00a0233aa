"""The ``nao-cpg`` command: runs the pipeline as a graph of node processes.

    nao-cpg demo      the whole pipeline, as node processes, into one folder (the README's main job)
    nao-cpg record    record the reference gait (sim, walk and recorder nodes) to a bag, with figures
    nao-cpg learn     the CPG learns the recorded gait: cpg.yaml, thesis Fig. 5.1.x / 3.1.6-7, learn.yaml
    nao-cpg walk      the learned (or, --tuned, the GA's best) CPG walks the robot (sim, cpg, recorder nodes)
    nao-cpg ga        the thesis' GA experiment 1 or 2, or experiment 3, on parallel worker processes (ga_node)
    nao-cpg terrain   the reference walk and the CPG on the thesis' terrains (step, inclines, rough)
    nao-cpg push      pushes of growing impulse at random gait phases: the CPG walk's survival rate
    nao-cpg calibrate the CPG walker's speed and turn rate per swing amplitude: its cmd_vel map
    nao-cpg report    report.md from what the stages measured, next to the thesis, with a GIF of the walk
    nao-cpg picture   render the robot standing to a PNG (no display needed)
    nao-cpg urdf      regenerate urdf/nao.urdf from the facts (--check: fail if it is stale)
    nao-cpg bag       bag tools: `bag reindex BAG` rebuilds metadata.yaml from the storage files
"""
from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path


def _record(args) -> int:
    from nao_cpg.stages.record import record_reference
    r = record_reference(args.output, distance_m=args.distance, arm_swing=not args.no_arm_swing,
                         storage=args.storage, domain_id=args.domain_id)
    print(f"[record] walked {r.distance_m:.3f} m forward ({r.lateral_m:+.3f} m sideways, heading "
          f"{r.heading_deg:+.1f} deg) in {r.walk_s:.2f} s of sim time: {r.speed_m_s:.3f} m/s "
          f"({r.steady_speed_m_s:.3f} m/s steady), no fall")
    print(f"[record] gait period {r.period_s:.3f} s, {r.steady_cycles} steady cycles; bag {r.bag} "
          f"({sum(r.messages.values())} messages)")
    for f in r.figures:
        print(f"[record] figure {f}")
    return 0


def _learn(args) -> int:
    from nao_cpg.stages.learn import learn_cpg
    r = learn_cpg(args.output, bag=args.bag, source=args.source, compare_rates=not args.no_rates)
    print(f"[learn] reproduction over 10 cycles: RMS legs <= {r.rms_legs_max:.4f} rad, arms <= {r.rms_arms_max:.4f} "
          f"rad; fundamental {r.learned_fundamental_hz[0]:.4f}-{r.learned_fundamental_hz[1]:.4f} Hz "
          f"(gait {r.fundamental_hz:.4f} Hz); network {r.model}")
    for f in r.figures:
        print(f"[learn] figure {f}")
    return 0


def _ga_options(args: argparse.Namespace) -> dict:
    """The ga subcommand's arguments as run_ga_stage / prepare_ga take them (besides the output)."""
    return {k: getattr(args, k) for k in ("experiment", "workers", "population", "generations", "episode_s", "seed",
                                          "objective", "max_learning_s", "optimizer", "conditions", "validate_top",
                                          "validate_s")}


def _ga(args) -> int:
    from nao_cpg.ga import load_checkpoint
    from nao_cpg.stages.ga import run_ga_stage
    out = run_ga_stage(args.output, **_ga_options(args), domain_id=args.domain_id)
    best = load_checkpoint(out)["history"][-1]
    print(f"[ga] done: best cost {best['best_cost']:.4g}; log {out / 'individuals.csv'}, "
          f"best params {out / 'best.yaml'}, "
          f"plot {out / 'fitness.png'}")
    return 0


def _walk(args) -> int:
    from nao_cpg.stages import InputError, default_cpg_file, output_folder
    from nao_cpg.stages.course import Leg, parse_course
    from nao_cpg.stages.walk import walk_cpg
    steered = args.course or args.vx is not None or args.wz is not None
    if steered and (args.tuned or (args.course and (args.vx is not None or args.wz is not None))):
        raise InputError("--course, or --vx/--wz, steers the calibrated model: not with --tuned, nor both")
    course = (parse_course(args.course) if args.course else
              [Leg(args.vx or 0.0, args.wz or 0.0, args.seconds)]) if steered else None
    out = output_folder(args.output)
    params = out / "ga" / "best.yaml" if args.tuned else None
    if params is not None and not params.exists():
        print(f"[nao-cpg] walk --tuned: no {params}; run `nao-cpg ga --output {out}` first", file=sys.stderr)
        return 1
    walk_cpg(out, seconds=args.seconds, params_file=params, domain_id=args.domain_id, course=course,
             model_file=default_cpg_file(out) if steered else None)  # it prints what it walked
    return 0


def _report(args) -> int:
    from nao_cpg.stages.report import write_report
    r = write_report(args.output)
    for name, (ours, thesis) in r.headline.items():
        print(f"[report] {name}: {ours} (thesis: {thesis})")
    if r.missing:
        print(f"[report] not run: {', '.join(r.missing)}")
    print(f"[report] {r.path}")
    return 0


def _terrain(args) -> int:
    from nao_cpg.stages.terrain import run_terrain_study
    from nao_cpg.stages.terrain import TERRAIN_NAMES
    run_terrain_study(args.output, trials=args.trials, gaits=args.gaits, cpg_file=args.cpg_file, seed=args.seed,
                      workers=args.workers, terrains=args.terrains or TERRAIN_NAMES,
                      walker_params=_walker_params(args))  # it prints the table
    return 0


def _calibrate(args) -> int:
    from nao_cpg.stages.calibrate import line, run_calibration
    keys = line(args.sagittal, args.towards_fast)
    run_calibration(args.output, cpg_file=args.cpg_file, keys=keys, turn=args.turn,
                    seconds=args.seconds, workers=args.workers)  # it prints what it measured
    return 0


def _walker_params(args) -> dict | None:
    from nao_cpg.stages.walk import read_params_file
    return read_params_file(args.walker_params) if args.walker_params else None


def _push(args) -> int:
    from nao_cpg.stages.push import run_push_study
    run_push_study(args.output, impulses_ns=args.impulses, directions=args.directions, trials=args.trials,
                   cpg_file=args.cpg_file, seed=args.seed, workers=args.workers,
                   gait=args.gait, walker_params=_walker_params(args))  # it prints the table
    return 0


#: The demo's GA budget (finishes in a few minutes on 2 cores); --thesis-ga: the thesis' size.
DEMO_GA = {"experiment": 2, "population": 6, "generations": 2, "episode_s": 10.0, "validate_top": 2, "validate_s": 20.0}
THESIS_GA = {"experiment": 2, "population": 30, "generations": 20, "episode_s": 20.0, "validate_top": 5,
             "validate_s": 60.0}
DEMO_TERRAIN = {"trials": 1, "gaits": ["reference", "cpg"]}
DEMO_PUSH = {"trials": 2, "impulses": [1.0, 2.5, 4.0], "directions": ["forward", "backward", "lateral"]}


def demo_stages(args: argparse.Namespace) -> list[tuple[str, object, argparse.Namespace]]:
    """The demo's stages in order: (what it does, the subcommand's function, its arguments). A stage
    gets its subcommand's defaults, the demo's own arguments (output, domain id, seconds, ...) and the
    demo's budget, with what the budget flags give in place of the constants above."""
    from nao_cpg.stages import per_cell

    ga_flags = ("population", "generations", "episode_s")
    demo = {k: v for k, v in vars(args).items() if k not in ("func", "command", "trials", "terrains", *ga_flags)}
    ga = {**(THESIS_GA if args.thesis_ga else DEMO_GA),
          **{k: getattr(args, k) for k in ga_flags if getattr(args, k) is not None}}
    trials = {} if args.trials is None else {"trials": args.trials}
    terrain, push = {**DEMO_TERRAIN, **trials}, {**DEMO_PUSH, **trials}
    if args.terrains:
        terrain["terrains"] = args.terrains

    def stage(name: str, what: str, **budget) -> tuple[str, object, argparse.Namespace]:
        defaults = vars(parser().parse_args([name]))
        return what, defaults["func"], argparse.Namespace(**{**defaults, **demo, **budget})
    return [stage("record", "record the reference gait"),
            stage("learn", "learn the CPG"),
            stage("walk", "walk with the learned CPG"),
            stage("ga", f"tune the CPG with the GA ({ga['population']} x {ga['generations']}, "
                        f"{ga['episode_s']:g} s episodes)", **ga),
            stage("walk", "walk with the tuned CPG", tuned=True),
            stage("ga", "tune the walker's gait with CMA-ES (experiment 3, the same budget)",
                  **{**ga, "experiment": 3, "optimizer": "cmaes"}),
            stage("terrain", f"terrain study ({per_cell(terrain['trials'])}; `nao-cpg terrain` for more)", **terrain),
            stage("push", f"push study ({per_cell(push['trials'])}; `nao-cpg push` for more)", **push),
            stage("report", "report")]


def _demo(args) -> int:
    """The pipeline, stage after stage, into one output folder."""
    from nao_cpg.stages import output_folder
    from nao_cpg.stages.ga import prepare_ga
    out = output_folder(args.output)
    stages = demo_stages(args)
    for _, stage, stage_args in stages:  # a GA setting the GA stage would refuse, refused before the first stage
        if stage is _ga:
            prepare_ga(stage_args.output, **_ga_options(stage_args))
    from nao_cpg.sim.picture import write_picture
    print(f"[demo] picture: {write_picture(out / 'nao_standing.png')}")
    for k, (what, stage, stage_args) in enumerate(stages, 1):
        print(f"[demo] stage {k}/{len(stages)}: {what} into {out}")
        status = stage(stage_args)
        if status:
            return status
    return 0


def _picture(args) -> int:
    from nao_cpg.stages import output_folder
    output_folder(Path(args.output).parent)  # --output is the PNG file
    from nao_cpg.sim.picture import write_picture
    print(write_picture(Path(args.output), posture=args.posture))
    return 0


def _urdf(args) -> int:
    from nao_cpg.model import urdf
    return urdf.main(["--check"] if args.check else [])


def _bag_reindex(args) -> int:
    from nao_cpg.bag import BagError, reindex
    try:
        r = reindex(args.bag)
    except BagError as exc:
        print(f"[nao-cpg] bag reindex: {exc}", file=sys.stderr)
        return 2
    state = "closed" if r.complete else "not closed: what its files hold"
    print(f"[bag] {r.metadata_path}: {r.storage}, {r.message_count} messages ({state}; {r.summary})")
    return 0


def _interrupted(signum, frame):
    raise KeyboardInterrupt(signal.Signals(signum).name)


def _add_output(p: argparse.ArgumentParser, reads: str = "") -> None:
    p.add_argument("--output", default="out", help=f"output folder (default: out){reads}")


#: The ROS 2 docs' domain ids that cannot clash with Linux's ephemeral ports (32768-60999), less 232,
#: where the loopback-only graph's discovery ports (nao_cpg.graph) pass 65535.
DOMAIN_IDS = (range(0, 102), range(215, 232))


def _domain_id(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not any(value in r for r in DOMAIN_IDS):
        raise argparse.ArgumentTypeError(f"{value} is not a usable ROS domain id: use 0-101 or 215-231")
    return value


def _add_domain_id(p: argparse.ArgumentParser) -> None:
    p.add_argument("--domain-id", type=_domain_id, default=None,
                   help="ROS_DOMAIN_ID, 0-101 or 215-231 (the ROS 2 docs' ranges less 232: other ids clash with "
                        "Linux's ephemeral ports or pass the highest UDP port; default: a free one of 1-100)")
    p.add_argument("--allow-network", action="store_true",
                   help="let other hosts reach the nodes (DDS on every interface, your own DDS settings; "
                        "= NAO_CPG_ALLOW_NETWORK=1). Default: loopback and shared memory only")


def _add_terrains(p: argparse.ArgumentParser, default=None) -> None:
    from nao_cpg.stages.terrain import TERRAIN_NAMES
    p.add_argument("--terrains", nargs="+", default=default, choices=TERRAIN_NAMES, metavar="TERRAIN",
                   help=f"the terrains of the terrain study (default: all: {', '.join(TERRAIN_NAMES)})")


def _add_study(p: argparse.ArgumentParser, trials: int, trials_help: str) -> None:
    """The arguments terrain and push share."""
    _add_output(p, ": reads cpg_tuned.yaml or cpg.yaml")
    p.add_argument("--trials", type=int, default=trials, help=f"{trials_help} (default {trials})")
    p.add_argument("--cpg-file", default=None, help="the CPG to walk (default: <output>/cpg_tuned.yaml, else cpg.yaml)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    p.add_argument("--walker-params", default=None, metavar="FILE",
                   help="the walker_tuned gait's inputs and feedback: a params file (experiment 3's best.yaml)")


def _add_demo_and_record(sub) -> None:
    """``demo`` and ``record``: the demo records first, so it takes record's arguments and its own."""
    for name, func, text in (("demo", _demo, "the whole pipeline: picture, record, learn, walk, GA (a small budget), "
                                              "walk tuned, terrain, push, report"),
                             ("record", _record,
                              "record the reference gait (moveTo straight ahead) to a bag, with figures")):
        p = sub.add_parser(name, help=text)
        _add_output(p)
        p.add_argument("--distance", type=float, default=1.0, help="moveTo distance straight ahead (m, default 1.0)")
        p.add_argument("--no-arm-swing", action="store_true", help="arms hold StandInit (default: they swing)")
        p.add_argument("--storage", default="mcap", choices=("mcap", "sqlite3"), help="rosbag2 storage")
        _add_domain_id(p)
        if name == "demo":
            _add_demo_budget(p)
        p.set_defaults(func=func)


def _add_demo_budget(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seconds", type=float, default=20.0, help="sim seconds of each CPG walk (default 20)")
    p.add_argument("--thesis-ga", action="store_true",
                   help=f"the GA at the thesis' size {THESIS_GA} (default {DEMO_GA}; ~25 min on 2 cores)")
    p.add_argument("--population", type=int, default=None, help="the GA's population (overrides the above)")
    p.add_argument("--generations", type=int, default=None, help="the GA's generations (overrides the above)")
    p.add_argument("--episode-s", type=float, default=None,
                   help="sim seconds per GA episode (overrides the above)")
    p.add_argument("--trials", type=int, default=None,
                   help=f"trials per cell of the terrain and push studies (default {DEMO_TERRAIN['trials']} "
                        f"and {DEMO_PUSH['trials']})")
    _add_terrains(p)
    p.add_argument("--no-rates", action="store_true",
                   help="learn without the thesis' low/high learning-rate comparison (as `learn --no-rates`)")


def _add_walk(sub) -> None:
    wa = sub.add_parser("walk", help="walk the robot with the learned CPG (--tuned: with the GA's best parameters)")
    _add_output(wa, ": reads cpg.yaml / ga/best.yaml")
    wa.add_argument("--tuned", action="store_true", help="learn with <output>/ga/best.yaml, then walk")
    wa.add_argument("--seconds", type=float, default=20.0, help="sim seconds to walk (default 20)")
    wa.add_argument("--vx", type=float, default=None,
                    help="steer the calibrated walker (`nao-cpg calibrate`) at this forward speed (m/s), as cmd_vel")
    wa.add_argument("--wz", type=float, default=None, help="... and this turn rate (rad/s, > 0 left)")
    wa.add_argument("--course", nargs="+", metavar="VX,WZ,SECONDS", default=None,
                    help="a scripted course of cmd_vel legs, e.g. 0.08,0,10 0.08,0.3,5.2 0.08,0,10; its x-y path "
                         "goes to figures/walk_course_path.png")
    _add_domain_id(wa)
    wa.set_defaults(func=_walk)


def _add_studies(sub) -> None:
    """``terrain`` and ``push``."""
    te = sub.add_parser("terrain", help="success rates of the reference walk and the CPG on the thesis' terrains")
    _add_study(te, 3, "trials per gait and terrain")
    te.add_argument("--gaits", nargs="+", default=["reference", "cpg"],
                    help="reference, cpg (open loop, the thesis), walker (the CPG with feedback: body rhythm, "
                         "heading hold, ankle pitch reflex) and/or walker_tuned (the walker with --walker-params)")
    _add_terrains(te)
    te.set_defaults(func=_terrain)
    pu = sub.add_parser("push", help="survival rate of the CPG walk against push impulse (forward, backward, lateral)")
    _add_study(pu, 20, "pushes per impulse and direction")
    pu.add_argument("--impulses", type=float, nargs="+", default=[1.0, 1.5, 2.0, 2.5, 3.0, 4.0], help="N s")
    pu.add_argument("--directions", nargs="+", default=["forward", "backward", "lateral"])
    pu.add_argument("--gait", default="cpg", choices=("cpg", "walker", "walker_tuned"),
                    help="cpg: the open-loop CPG (the thesis, default); walker: with feedback (body rhythm, "
                         "heading hold, ankle pitch reflex); walker_tuned: the walker with --walker-params")
    pu.set_defaults(func=_push)


def _add_report(sub) -> None:
    rp = sub.add_parser("report", help="report.md next to the thesis, from the files of the output folder")
    _add_output(rp)
    rp.set_defaults(func=_report)


def _add_learn(sub) -> None:
    le = sub.add_parser("learn", help="learn the CPG from the recorded gait, with the thesis' figures")
    _add_output(le)
    le.add_argument("--bag", default=None,
                    help="bag to learn from (default: <output>/reference_walk, else the shipped one)")
    le.add_argument("--source", default="joint_trajectory", choices=("joint_trajectory", "joint_states"),
                    help="the walk's commands (default) or the measured angles (as the thesis)")
    le.add_argument("--no-rates", action="store_true", help="skip the thesis' low/high learning-rate comparison")
    le.set_defaults(func=_learn)


def _add_ga(sub) -> None:
    g = sub.add_parser("ga", help="tune the CPG with the thesis' GA on parallel workers (resumes from --output)")
    _add_output(g, "; the GA writes <output>/ga")
    g.add_argument("--experiment", type=int, default=1, choices=(1, 2, 3),
                   help="1: epsilon, eta in [0.001, 1]; 2: + gamma, mu in [0.001, 2]; 3: the walker's inputs and "
                        "reflex gain, learned once")
    g.add_argument("--optimizer", default="ga", choices=("ga", "cmaes"), help="pygad's GA or CMA-ES")
    g.add_argument("--workers", type=int, default=None, help="worker processes, >= 1 (default: one per core)")
    g.add_argument("--population", type=int, default=30)
    g.add_argument("--generations", type=int, default=20)
    g.add_argument("--episode-s", type=float, default=20.0, help="sim seconds per episode (default 20)")
    g.add_argument("--seed", type=int, default=0)
    g.add_argument("--objective", default="thesis",
                   help="thesis, distance_fall_penalty, cop_margin, heading, robust_worst, robust_mean")
    g.add_argument("--conditions", nargs="+", default=None, metavar="NAME",
                   help="the robust objectives' conditions (default flat push_backward incline_up_6)")
    g.add_argument("--max-learning-s", type=float, default=150.0, help="each episode's learning budget (s)")
    g.add_argument("--validate-top", type=int, default=5, metavar="N",
                   help="the best N genes walk --validate-s on flat ground after the last generation; best.yaml "
                        "gets the farthest of them that did not fall (0: the lowest cost; default 5)")
    g.add_argument("--validate-s", type=float, default=60.0, help="sim seconds of each validation walk (default 60)")
    _add_domain_id(g)
    g.set_defaults(func=_ga)


def _add_tools(sub) -> None:
    """``picture``, ``urdf`` and ``bag``."""
    pic = sub.add_parser("picture", help="render the robot to a PNG")
    pic.add_argument("--output", default="docs/nao_standing.png")
    pic.add_argument("--posture", default="StandInit")
    pic.set_defaults(func=_picture)
    ur = sub.add_parser("urdf", help="regenerate urdf/nao.urdf from the facts")
    ur.add_argument("--check", action="store_true", help="exit 1 if the committed file is stale")
    ur.set_defaults(func=_urdf)
    bg = sub.add_parser("bag", help="bag tools (reindex)")
    bag_sub = bg.add_subparsers(dest="bag_command", required=True)
    ri = bag_sub.add_parser("reindex", help="rebuild BAG/metadata.yaml from its .mcap/.db3 files "
                                            "(a bag whose recorder was killed), as `ros2 bag reindex` does")
    ri.add_argument("bag", help="the bag folder")
    ri.set_defaults(func=_bag_reindex)


#: The subcommands' parsers, added in this order (the order ``nao-cpg --help`` lists them in).
def _add_calibrate(sub) -> None:
    from nao_cpg.stages import calibrate
    ca = sub.add_parser("calibrate", help="measure the CPG walker's speed and turn rate along a line of its "
                                          "inputs: the cmd_vel map, saved into the model file")
    _add_output(ca, ": reads and updates cpg_tuned.yaml or cpg.yaml")
    ca.add_argument("--cpg-file", default=None, help="the model (default: <output>/cpg_tuned.yaml, else cpg.yaml)")
    ca.add_argument("--sagittal", type=float, nargs="*", default=list(calibrate.SAGITTAL),
                    help="the line's slow keys: the learned gait at these sagittal swings")
    ca.add_argument("--towards-fast", type=float, nargs="*", default=list(calibrate.TOWARDS_FAST),
                    help="the line's fast keys: these fractions of the way from the learned gait to the fast "
                         "gait (docs/cpg.md)")
    ca.add_argument("--turn", type=float, default=calibrate.TURN, help="the turn input of the turning walks")
    ca.add_argument("--seconds", type=float, default=calibrate.SECONDS, help="sim seconds per walk")
    ca.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    ca.set_defaults(func=_calibrate)


SUBCOMMANDS = (_add_demo_and_record, _add_walk, _add_studies, _add_calibrate, _add_report, _add_learn, _add_ga,
               _add_tools)


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="nao-cpg", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="command", required=True)
    for add in SUBCOMMANDS:
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from nao_cpg.stages import StageError
    if getattr(args, "allow_network", False):
        from nao_cpg.graph import ALLOW_NETWORK_ENV
        os.environ[ALLOW_NETWORK_ENV] = "1"  # read by every NodeGraph the stage starts
        print("[nao-cpg] --allow-network: the nodes listen on every interface; any host that can reach this "
              "machine can discover and command them", file=sys.stderr)
    # `kill` ends the graph like Ctrl-C does (the nodes run in sessions of their own: nothing else
    # would end them). An ignored SIGINT (started in the background by a shell) stays ignored.
    signal.signal(signal.SIGTERM, _interrupted)
    try:
        return args.func(args)
    except StageError as exc:
        print(f"[nao-cpg] {args.command} failed: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        print("[nao-cpg] interrupted; every process it started has been stopped", file=sys.stderr)
        return 128 + (signal.SIGTERM if str(exc) == "SIGTERM" else signal.SIGINT)


if __name__ == "__main__":
    sys.exit(main())
