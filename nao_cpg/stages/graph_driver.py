"""What the stages do on a running node graph through a ``nao_cpg.client.GraphClient``: bounded waits,
Trigger calls, the recorder's readiness, odometry poses; a failure is a StageError that names what
did not happen, the nodes that died and where their logs are."""
from __future__ import annotations

import re
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable

from nao_cpg.geometry import yaw_of_quaternion
from nao_cpg.graph import NodeGraph
from nao_cpg.stages import StageError
from nao_cpg.stamps import stamp_seconds

if TYPE_CHECKING:
    from nav_msgs.msg import Odometry

    from nao_cpg.client import GraphClient

START_TIMEOUT = 60.0  # wall s for the node processes to come up and discover each other
CALL_TIMEOUT = 30.0


def pose(msg: Odometry) -> tuple[float, float, float]:
    """(x, y, yaw) of an Odometry message."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    return p.x, p.y, yaw_of_quaternion(q.x, q.y, q.z, q.w)


def stamp(msg: Any) -> float:
    """A stamped message's header time, s."""
    return stamp_seconds(msg.header.stamp)


class GraphDriver:
    """The waits, service calls and failures of a stage on a running graph, every wait bounded; a
    StageError names what did not happen, the nodes that died and where their logs are."""

    def __init__(self, graph: NodeGraph, ros: GraphClient, tag: str, log: Callable[[str], Any] = print):
        self.graph, self.ros, self.tag, self.log = graph, ros, tag, log

    def alive(self) -> bool:
        return all(p.poll() is None for p in self.graph.procs)

    def failed(self, why: str) -> StageError:
        dead = [f"{Path(p.args[0]).name} exited with {p.returncode}" for p in self.graph.procs if p.poll() is not None]
        return StageError(f"{why}{' (' + ', '.join(dead) + ')' if dead else ''}; node logs in {self.graph.workdir}")

    def wait(self, condition, timeout: float, what: str) -> None:
        if not self.ros.spin_until(lambda: condition() or not self.alive(), timeout) or not self.alive():
            raise self.failed(f"{what} within {timeout:.0f} s")

    def trigger(self, service: str, timeout: float = CALL_TIMEOUT) -> str:
        from std_srvs.srv import Trigger
        response = self.ros.call(Trigger, service, timeout=timeout)
        if not response.success:
            raise self.failed(f"{service}: {response.message}")
        self.log(f"[{self.tag}] {service}: {response.message or 'ok'}")
        return response.message

    def set_parameter(self, node: str, name: str, value, timeout: float = CALL_TIMEOUT) -> None:
        from rcl_interfaces.srv import SetParameters

        from nao_cpg.nodes.messages import parameter
        request = SetParameters.Request(parameters=[parameter(name, value)])
        (result,) = self.ros.call(SetParameters, f"{node}/set_parameters", request, timeout=timeout).results
        if not result.successful:
            raise self.failed(f"{node}: {name} = {value!r} refused: {result.reason}")

    def wait_recorder_matched(self, timeout: float = START_TIMEOUT) -> None:
        """Until recorder_node hears a publisher on every topic it records."""
        from std_srvs.srv import Trigger
        deadline = time.monotonic() + timeout
        while True:
            status = self.ros.call(Trigger, "recorder_node/status", timeout=timeout).message
            unmatched = [t for t, n in re.findall(r"(\S+): (\d+) publisher", status) if int(n) == 0]
            if not unmatched:
                return
            if time.monotonic() > deadline or not self.alive():
                raise self.failed(f"recorder_node matched no publisher on {', '.join(unmatched)}")
            self.ros.spin_for(0.2)
