"""The README's main job, `nao-cpg demo`, run as a user would: it exits 0, prints what it saw,
writes a picture that decodes, and leaves no node process behind, also when interrupted."""
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from matplotlib import image

NAO_CPG = Path(sys.executable).parent / "nao-cpg"
pytestmark = pytest.mark.graph


def _node_processes_under(folder: Path) -> str:
    return subprocess.run(["pgrep", "-af", str(folder)], capture_output=True, text=True).stdout.strip()


def test_demo_stands_the_robot_and_writes_a_picture(tmp_path):
    out = tmp_path / "out"
    run = subprocess.run([str(NAO_CPG), "demo", "--seconds", "3", "--output", str(out)],
                         capture_output=True, text=True, timeout=180)
    assert run.returncode == 0, run.stdout + run.stderr
    assert "fallen: False" in run.stdout and "torso height 0.3" in run.stdout, run.stdout
    png = image.imread(out / "nao_standing.png")
    assert png.ndim == 3 and png.shape[0] > 100 and png.shape[1] > 100 and png.std() > 0.05
    assert _node_processes_under(out) == ""


def test_demo_interrupted_stops_everything_it_started(tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen([str(NAO_CPG), "demo", "--seconds", "600", "--output", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 120
        while "t=" not in (line := proc.stdout.readline()) and time.monotonic() < deadline:
            assert line or proc.poll() is None, "demo ended before it started watching"
        assert _node_processes_under(out), "the demo's sim_node is not running"
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, rest
    assert _node_processes_under(out) == ""
