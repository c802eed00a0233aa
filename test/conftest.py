"""Shared test set-up: one DDS domain per pytest run, a test-side ROS node, and node graphs that end.

At import time (before anything can call ``rclpy.init``) the run claims a ROS_DOMAIN_ID of its own
and sets, in os.environ, a temporary ``ROS_LOG_DIR`` and the DDS settings of nao_cpg.graph.ros_env
(Fast DDS on loopback and shared memory only, ``config/fastdds_localhost.xml``), so neither the test
process nor the node processes it starts hear (or disturb) any other ROS 2 graph on the machine —
including other pytest runs (each pytest-xdist worker is its own process and claims its own id) —
and no other host reaches them (``NAO_CPG_ALLOW_NETWORK`` is removed; test_network.py opts in for
its one graph that must be reachable). rclpy is imported only by the fixtures that need it: the
pure-module tests run without it.

Fixtures
    ros_node      (session)  the test-side nao_cpg.client.GraphClient (own rclpy context, shut down at the end)
    ros           (function) helpers around it — listen / publisher / call / spin_until — whose
                             subscriptions, publishers and clients are destroyed after the test
    spin_until    (function) ``spin_until(condition, timeout) -> bool``: spin the test node until
                             ``condition()`` is true or ``timeout`` wall seconds have passed
    graph         (function) a nao_cpg.graph.NodeGraph on the run's domain; every process is ended at
                             teardown, whether the test passed or not
    module_graph  (module)   the same, shared by the tests of one module
When a test fails, the logs its node processes wrote during the test are added to its report.
SIGTERM to pytest is turned into Ctrl-C, so that the teardowns still end the node processes; an
ignored SIGINT (a run started in the background) is restored, so the processes it starts take Ctrl-C.
Markers (setup.cfg): ``graph`` for tests that start node processes, ``colcon`` for the colcon build.
"""
from __future__ import annotations

import atexit
import os
import shutil
import signal
import sys
import tempfile
import time
import weakref
from pathlib import Path

import pytest

from nao_cpg.graph import ALLOW_NETWORK_ENV, DDS_ENV_KEYS, NodeGraph, free_domain_id, ros_env


# ------------------------------------------------------------------ the run's own DDS domain
DOMAIN_ID = free_domain_id()  # claimed (flock) for the life of this process: no other run shares it
ROS_LOG_DIR = tempfile.mkdtemp(prefix="nao_cpg_test_ros_log_")
atexit.register(shutil.rmtree, ROS_LOG_DIR, True)
# The test process joins the graphs as one of their processes: the same DDS settings as NodeGraph
# gives them (loopback-only Fast DDS profile, discovery on 127.0.0.1), not only the same domain.
_ROS_ENV = ros_env(DOMAIN_ID, ROS_LOG_DIR, allow_network=False)
for _key in (*DDS_ENV_KEYS, ALLOW_NETWORK_ENV):
    os.environ.pop(_key, None)
os.environ.update({k: v for k, v in _ROS_ENV.items() if k in DDS_ENV_KEYS or k == "ROS_LOG_DIR"})
if sys.prefix not in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
    os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
        p for p in (os.environ.get("AMENT_PREFIX_PATH", ""), sys.prefix) if p)


def pytest_report_header(config):
    return (f"ROS_DOMAIN_ID={DOMAIN_ID} (claimed for this run), loopback-only DDS "
            f"(FASTDDS_DEFAULT_PROFILES_FILE={_ROS_ENV['FASTDDS_DEFAULT_PROFILES_FILE']})")


# ------------------------------------------------------------------ node graphs that always end
_GRAPHS: "weakref.WeakSet[NodeGraph]" = weakref.WeakSet()


@atexit.register
def _stop_leftover_graphs() -> None:  # last resort (e.g. pytest killed between setup and teardown)
    for g in list(_GRAPHS):
        g.stop()


def _open_graph(workdir: Path):
    g = NodeGraph(domain_id=DOMAIN_ID, workdir=workdir)
    _GRAPHS.add(g)
    try:
        yield g
    finally:
        g.stop()
        _GRAPHS.discard(g)


@pytest.fixture
def graph(tmp_path):
    """A NodeGraph on the run's domain; all its processes are ended at teardown."""
    yield from _open_graph(tmp_path / "graph")


@pytest.fixture(scope="module")
def module_graph(tmp_path_factory):
    """A NodeGraph shared by a module's tests; all its processes are ended after the module."""
    yield from _open_graph(tmp_path_factory.mktemp("module_graph"))


@pytest.fixture
def sim():
    """An in-process NaoSim (pybullet DIRECT, StandInit at the origin), closed at teardown."""
    from nao_cpg.sim import NaoSim

    with NaoSim() as s:
        yield s


def _sigterm_as_ctrl_c(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


# pytest ends on SIGTERM without teardown, which would leave the node processes (own sessions)
# running: make SIGTERM a Ctrl-C, on which pytest runs the teardowns that end them.
if signal.getsignal(signal.SIGTERM) is signal.SIG_DFL:
    signal.signal(signal.SIGTERM, _sigterm_as_ctrl_c)
# Started from a shell without job control (``./.ci/run &``, nohup), this process ignores SIGINT and
# every process it starts would inherit that: the tests that stop a node or nao-cpg with Ctrl-C
# would see it ignored. A handler (unlike SIG_IGN) is reset to the default at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)

# The files that take longest go first: ``./run test`` hands whole files to its processes in
# collection order (--no-loadscope-reorder: by default xdist sends the files with most tests first),
# and a long file started last would leave one process working alone at the end. The order is by the
# wall seconds each file took in its pass (measured 2026-12-25, docs/environment.md). The graph pass,
# in four processes: test_demo 161, test_cmd_vel 119, test_sim_commands 81, test_ga_node 79,
# test_record 71, test_recorder_replay 64, ... The first pass: test_realtime 95 (real time: it leaves
# the other process the cores), test_walk 29, then test_recorder_replay's real-time test 16. The two
# real-time files must not run at once: xdist hands each of the pass's 2 processes one file, then one
# more each, so files 1 and 3 of the pass go to the first process, one after the other. In the graph
# pass files 1 and 5 go to the first of its four processes: test_demo (~180 s there) is followed by a
# short one, test_colcon, not by test_ga_node (the pass took 279 s with test_demo + test_ga_node
# = 264 s in one process).
LONGEST_FIRST = ("test_realtime.py", "test_demo.py", "test_walk.py", "test_recorder_replay.py", "test_cmd_vel.py",
                 "test_sim_commands.py", "test_colcon.py", "test_ga_node.py", "test_record.py", "test_walk_stage.py",
                 "test_sim_node.py", "test_recorder_faults.py", "test_walk_node.py", "test_network.py",
                 "test_sim_lockstep.py", "test_cpg_node.py", "test_falls.py", "test_cli.py", "test_bad_input.py",
                 "test_cpg_walk.py", "test_sim.py", "test_push.py", "test_terrain.py", "test_bag_recovery.py",
                 "test_figures.py", "test_cpg.py")


def pytest_collection_modifyitems(session, config, items):
    rank = {name: k for k, name in enumerate(LONGEST_FIRST)}
    order = {id(item): k for k, item in enumerate(items)}
    items.sort(key=lambda item: (rank.get(item.path.name, len(rank)), order[id(item)]))


_STARTED = pytest.StashKey[float]()


@pytest.hookimpl(tryfirst=True)
def pytest_runtest_setup(item):
    item.stash[_STARTED] = time.time()


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """On failure, attach the logs its node processes wrote during the test to its report."""
    outcome = yield
    rep = outcome.get_result()
    if not rep.failed:
        return
    started = item.stash.get(_STARTED, 0.0) - 1.0
    for name, value in getattr(item, "funcargs", {}).items():
        if isinstance(value, NodeGraph):
            for log in sorted(value.workdir.glob("*.log")):
                if log.stat().st_mtime < started:
                    continue
                text = log.read_text(errors="replace")
                rep.sections.append((f"{name}: {log.name} (last 4000 chars)", text[-4000:]))


# ------------------------------------------------------------------ the test-side ROS node
@pytest.fixture(scope="session")
def ros_node():
    from nao_cpg.client import GraphClient
    session = GraphClient("nao_cpg_test")
    try:
        yield session
    finally:
        session.close()


class Ros:
    """The session's GraphClient for one test: a service that does not answer fails the test, and
    everything created through it is destroyed when the test ends."""

    def __init__(self, session):
        self.session = session
        self.node = session.node

    def __getattr__(self, name):
        return getattr(self.session, name)

    def call(self, srv_type, name: str, request=None, timeout: float = 10.0, retries: int = 0):
        from nao_cpg.client import ClientError
        try:
            return self.session.call(srv_type, name, request, timeout, retries)
        except ClientError as exc:
            pytest.fail(str(exc))

    def close(self) -> None:
        self.session.release()


@pytest.fixture
def ros(ros_node):
    helper = Ros(ros_node)
    try:
        yield helper
    finally:
        helper.close()


@pytest.fixture
def spin_until(ros):
    """``spin_until(condition, timeout) -> bool`` on the test node (never waits longer than timeout)."""
    return ros.spin_until


@pytest.fixture
def params(ros):
    """Parameters a test sets on sim_nodes (``params.set(name, value, node)``), put back when it ends."""
    from simnode import Params
    p = Params(ros)
    yield p
    p.restore()
