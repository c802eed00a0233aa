"""pybullet simulation of the NAO: world, setAngles semantics, sensors, terrain (no ROS import)."""
from nao_cpg.sim.commands import CommandError, JointCommander
from nao_cpg.sim.terrain import KINDS as TERRAIN_KINDS, Terrain
from nao_cpg.sim.sensors import ImuReading, TorsoState
from nao_cpg.sim.world import NaoSim, default_urdf

__all__ = ["CommandError", "JointCommander", "Terrain", "TERRAIN_KINDS", "NaoSim", "TorsoState",
           "ImuReading", "default_urdf"]
