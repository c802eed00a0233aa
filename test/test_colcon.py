"""The package as a ROS 2 user builds it: colcon build (ament_python) of a copy of this repository in a
temporary workspace, the installed layout `ros2 run` and `ros2 launch` rely on, and sim_node started
from the install (not from the editable source tree) with the installed parameter file."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = [pytest.mark.colcon, pytest.mark.graph]

REPO = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).parent / "colcon"
PY = f"python{sys.version_info.major}.{sys.version_info.minor}"
NOT_SOURCES = shutil.ignore_patterns(".git", ".venv", "venv", "build", "install", "log", "__pycache__",
                                     "*.egg-info", ".pytest_cache", "bench", "docs", ".ci")


def _colcon(ws: Path, *args: str, timeout: float = 300.0) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if not k.startswith("COLCON")}
    proc = subprocess.run([str(COLCON), "--log-base", str(ws / "log"), *args], cwd=ws, env=env,
                          stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, f"colcon {' '.join(args)} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return proc


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    if not COLCON.is_file():
        pytest.skip(f"colcon is not installed beside {sys.executable} (pip install -e '.[test]')")
    ws = tmp_path_factory.mktemp("colcon_ws")
    shutil.copytree(REPO, ws / "src" / "nao_cpg", ignore=NOT_SOURCES)
    return ws


@pytest.fixture(scope="module")
def install(workspace):
    """``colcon build`` (no --symlink-install): the install prefix of nao_cpg."""
    _colcon(workspace, "build", "--base-paths", "src", "--build-base", str(workspace / "build"),
            "--install-base", str(workspace / "install"))
    return workspace / "install" / "nao_cpg"


def test_colcon_sees_an_ament_python_package(workspace):
    # a maintainer e-mail catkin_pkg rejects would make colcon silently build plain Python instead
    out = _colcon(workspace, "list", "--base-paths", "src").stdout
    assert "nao_cpg" in out and "(ros.ament_python)" in out, out


def test_colcon_build_installs_the_ros_layout(install):
    site = install / "lib" / PY / "site-packages"
    for rel in ("lib/nao_cpg/sim_node",  # where `ros2 run nao_cpg sim_node` looks
                "lib/nao_cpg/nao-cpg",
                *(f"lib/nao_cpg/{n}" for n in ("walk_node", "recorder_node", "replay_node", "cpg_node", "ga_node")),
                "share/nao_cpg/package.xml",
                "share/nao_cpg/config/cpg_node.yaml",
                "share/nao_cpg/data/reference_walk/metadata.yaml",
                "share/nao_cpg/config/sim_node.yaml",
                "share/nao_cpg/urdf/nao.urdf",
                "share/nao_cpg/config/nao.rviz",
                *(f"share/nao_cpg/launch/{n}.launch.py" for n in ("sim", "walk", "cpg_walk", "record", "ga")),
                "share/ament_index/resource_index/packages/nao_cpg"):
        path = install / rel
        assert path.is_file(), f"{rel} missing from the colcon install"
        assert not path.is_symlink(), f"{rel} is a symlink without --symlink-install"
    assert os.access(install / "lib/nao_cpg/sim_node", os.X_OK)
    for rel in ("nao_cpg/nodes/sim_node.py", "nao_cpg/nodes/common.py", "nao_cpg/sim/world.py",
                "nao_cpg/model/nao_h25_v4.yaml"):  # the facts are package data of nao_cpg.model
        assert (site / rel).is_file(), f"{rel} missing from {site}"


def _install_env(base: dict, install: Path) -> dict:
    """The environment colcon's install/setup.bash gives (the parts that matter here)."""
    env = dict(base)
    site = install / "lib" / PY / "site-packages"
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(site), base.get("PYTHONPATH", "")) if p)
    env["AMENT_PREFIX_PATH"] = os.pathsep.join(p for p in (str(install), base.get("AMENT_PREFIX_PATH", "")) if p)
    return env


def test_installed_code_is_the_installed_copy(install):
    env = _install_env(os.environ, install)
    code = ("import nao_cpg.nodes.sim_node as n, nao_cpg.model as f, nao_cpg.sim as s; "
            "print(n.__file__); print(f.FACTS_FILE); print(s.default_urdf())")
    out = subprocess.run([sys.executable, "-c", code], env=env, cwd=str(install), capture_output=True,
                         text=True, timeout=60, stdin=subprocess.DEVNULL)
    assert out.returncode == 0, out.stderr
    node_file, facts, urdf = (Path(line) for line in out.stdout.split())
    site = install / "lib" / PY / "site-packages"
    assert node_file.resolve().is_relative_to(site.resolve()), f"sim_node imported from {node_file}, not the install"
    assert facts.resolve().is_relative_to(site.resolve()), f"facts read from {facts}"
    assert urdf.resolve() == (install / "share/nao_cpg/urdf/nao.urdf").resolve(), f"URDF found at {urdf}"


def test_installed_sim_node_runs_with_the_installed_params_file(install, graph, ros):
    from sensor_msgs.msg import JointState

    graph.env = _install_env(graph.env, install)
    graph.executables = [install / "lib" / "nao_cpg"]
    proc = graph.start("sim_node", params_file=install / "share/nao_cpg/config/sim_node.yaml",
                       params={"real_time_factor": 0.0}, namespace="/colcon", log="colcon_sim_node")
    assert Path(proc.args[0]).resolve() == (install / "lib/nao_cpg/sim_node").resolve()
    js = ros.listen(JointState, "/colcon/joint_states")

    def up():
        if proc.poll() is not None:
            pytest.fail(f"installed sim_node exited with {proc.returncode}:\n{graph.log('colcon_sim_node')}")
        return js.count >= 50

    assert ros.spin_until(up, 60.0), f"no joint_states from the installed sim_node:\n{graph.log('colcon_sim_node')}"
    assert len(js.last.name) == 26
    log = graph.log("colcon_sim_node")
    urdf = (install / "share/nao_cpg/urdf/nao.urdf").resolve()
    assert f"robot {urdf}" in log or f"robot {install / 'share/nao_cpg/urdf/nao.urdf'}" in log, \
        f"the installed sim_node did not load the installed URDF:\n{log}"
    assert graph.end(proc) == 0, f"sim_node did not end cleanly on SIGINT:\n{graph.log('colcon_sim_node')}"
