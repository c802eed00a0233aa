"""The README's main job, `nao-cpg demo`, interrupted as a user would (Ctrl-C, kill): every process
it started ends and the bag recorded so far stays readable; its stages run in order with their
subcommands' arguments; Ctrl-C ends a wait on rclpy. The whole run: test_demo.py."""
import signal
import subprocess
import time

import pytest

from nao_cpg import bag

from checks import NAO_CPG, TINY, node_processes_under

pytestmark = pytest.mark.graph


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["ctrl_c", "kill"])
def test_demo_interrupted_stops_everything_and_leaves_a_readable_bag(tmp_path, sig):
    out = tmp_path / "out"
    proc = subprocess.Popen([str(NAO_CPG), "demo", "--distance", "20", "--output", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline, said = time.monotonic() + 120, []
        while " x=" not in (line := proc.stdout.readline()) and time.monotonic() < deadline:
            said.append(line)
            assert line or proc.poll() is None, "demo ended before the robot walked:\n" + "".join(said)
        assert node_processes_under(out), "the demo's nodes are not running"
        proc.send_signal(sig)
        rest, _ = proc.communicate(timeout=120)  # the graph ends node by node, each SIGINT then SIGTERM then SIGKILL
    finally:
        if proc.poll() is None:
            proc.kill()
            # a demo that had to be killed leaves its nodes: they must not load the tests after this one
            subprocess.run(["pkill", "-9", "-f", str(out)], check=False)
    assert proc.returncode == 128 + sig, rest
    assert node_processes_under(out) == ""
    (partial,) = [p for p in (out / "graph" / "bags").iterdir()]
    assert len(bag.joint_states(partial).t) > 100  # the recorder closed what it had on Ctrl-C


def _stage_names(stages) -> list[str]:
    return [func.__name__.strip("_") for _, func, _ in stages]


@pytest.mark.parametrize("flag, size, trials", [
    ([], (6, 2, 10.0), (1, 2)), (["--thesis-ga"], (30, 20, 20.0), (1, 2)),
    (["--thesis-ga", "--generations", "3", "--trials", "4"], (30, 3, 20.0), (4, 4)),
    (TINY, (4, 1, 5.0), (1, 1))])
def test_demo_runs_the_stages_in_order_each_with_all_its_subcommands_arguments(flag, size, trials):
    from nao_cpg.cli import demo_stages, parser
    args = parser().parse_args(["demo", "--output", "/tmp/x", "--domain-id", "42", *flag])
    stages = demo_stages(args)
    assert _stage_names(stages) == ["record", "learn", "walk", "ga", "walk", "ga", "terrain", "push", "report"]
    for _, func, stage_args in stages:
        name = func.__name__.strip("_")
        wanted = vars(parser().parse_args([name])).keys() - {"func", "command"}
        assert wanted <= vars(stage_args).keys(), f"{name} lacks {wanted - vars(stage_args).keys()}"
        assert stage_args.output == "/tmp/x"
        if "domain_id" in wanted:
            assert stage_args.domain_id == 42
    thesis, walker = [a for _, f, a in stages if f.__name__ == "_ga"]
    assert (thesis.experiment, thesis.optimizer, thesis.population, thesis.generations, thesis.episode_s) == \
        (2, "ga", *size)
    assert (walker.experiment, walker.optimizer, walker.population, walker.generations, walker.episode_s) == \
        (3, "cmaes", *size)  # the walker's gait by CMA-ES, on the same budget
    by_name = {f.__name__.strip("_"): a for _, f, a in stages}
    assert (by_name["terrain"].trials, by_name["push"].trials) == trials
    assert by_name["terrain"].terrains == (["flat"] if "--terrains" in flag else None)  # None: all
    assert [a.tuned for _, f, a in stages if f.__name__ == "_walk"] == [False, True]


def test_ctrl_c_while_rclpy_takes_a_message_ends_the_wait_as_a_keyboard_interrupt(ros):
    """Ctrl-C during a callback is held until rclpy is done with the message, then raised: inside its
    message conversion it would come out as a RuntimeError that no Ctrl-C handling catches."""
    import os

    from std_msgs.msg import String
    pub = ros.publisher(String, "/ctrl_c_test/chatter")
    finished = []

    def callback(msg):
        os.kill(os.getpid(), signal.SIGINT)
        finished.append(sum(range(1000)))  # bytecode on which a signal handler would run

    ros.subscribe(String, "/ctrl_c_test/chatter", callback)
    assert ros.wait_for_subscriber(pub)
    pub.publish(String(data="hello"))
    with pytest.raises(KeyboardInterrupt):
        ros.spin_until(lambda: False, 10.0)
    assert finished, "the interrupt cut the callback short"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
