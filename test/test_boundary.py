"""The pure layers never need ROS: each one imports, and does its work, in a Python where rclpy cannot
be imported at all (an import hook refuses it), so neither a module-level nor a call-time import of
rclpy hides in them. One subprocess per package; no DDS, no nodes."""
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NO_ROS = """
import sys
class _NoRos:
    def find_spec(self, name, path=None, target=None):
        if name == "rclpy" or name.startswith("rclpy."):
            raise ImportError(f"{name} is blocked: the pure layers must not need it")
sys.meta_path.insert(0, _NoRos())
"""
WORK = {
    "model": "from nao_cpg import model; assert len(model.joint_names()) == 26 and model.posture('StandInit')",
    "sim": "from nao_cpg.sim import NaoSim; s = NaoSim(); s.run(0.1); s.set_angles(['HeadYaw'], [0.3]); s.close()",
    "walk": ("from nao_cpg.walk import WalkEngine; e = WalkEngine(); e.move_to(0.2, 0, 0); "
             "[e.step() for _ in range(60)]"),
    "episode": ("from nao_cpg.sim import NaoSim; from nao_cpg.walk import WalkEngine; from nao_cpg.episode import run; "
                "s = NaoSim(); e = WalkEngine(control_hz=s.control_hz); e.move_to(0.1, 0, 0); "
                "assert run(s, e, 30).ticks == 30; s.close()"),
    "cpg": ("import numpy as np; from nao_cpg import cpg; t = np.arange(0, 6, 0.01); "
            "q = (0.2 * np.sin(2 * np.pi * 1.2 * t))[:, None]; "
            "net, log = cpg.learn(t, q, cpg.CpgParameters(n_oscillators=3), stop=cpg.StopRule(max_time_s=5.0)); "
            "cpg.reproduce(net, 1.0, 0.01)"),
    "ga": ("from nao_cpg.ga import EpisodeResult, cost_of; "
           "assert abs(cost_of('thesis', EpisodeResult(0.99))[0] - 1.0) < 1e-12"),
    "bag": ("from nao_cpg import bag; from nao_cpg.files import package_file; "
            "b = package_file('data/reference_walk'); assert bag.info(b).topics and len(bag.joint_states(b).t) > 100"),
    "cdr": ("from nao_cpg import cdr; data = cdr.joint_state(1.5, ['HeadYaw'], [0.25]); "
            "assert cdr.read_joint_state(data)[1] == ['HeadYaw']"),
    "geometry, stamps, files": ("from nao_cpg import geometry, stamps, files; "
                                "geometry.displacement((0, 0, 0), (1, 0, 0)); "
                                "assert stamps.to_sec_nanosec(1.5) == (1, 500000000); "
                                "files.package_file('urdf/nao.urdf')"),
    "stages.learn (finding the bag)": ("from pathlib import Path; from nao_cpg.stages.learn import default_teach_bag; "
                                       "default_teach_bag(Path('/nonexistent'))"),
}


@pytest.mark.parametrize("layer", list(WORK))
def test_a_pure_layer_works_where_rclpy_cannot_be_imported(layer):
    done = subprocess.run([sys.executable, "-c", NO_ROS + WORK[layer]], cwd=ROOT, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, f"{layer}:\n{done.stderr[-3000:]}"
