"""Drive an in-process simulator with a ``WalkEngine`` (for tests, benchmarks and scripts).

The engine is a controller of ``nao_cpg.episode.run`` as it is (``names``, ``dt``, ``step()``); this
adds what only an engine has: odometry feedback (``observe_torso``) and ending when it stands again.
Nothing here imports pybullet or ROS.
"""
from __future__ import annotations

from typing import Callable

from nao_cpg import episode


def drive(sim, engine, seconds: float, run: episode.Episode | None = None, until_stopped: bool = False,
          feedback: bool = False, callback: Callable[[int], None] | None = None) -> episode.Episode:
    """Tick ``sim`` with ``engine`` for up to ``seconds`` of sim time (``round(seconds * control_hz)``
    ticks; stop at a fall, or, with ``until_stopped``, at the first tick after which the engine no
    longer walks). ``feedback`` passes the measured torso pose to ``engine.observe_torso`` before every
    step. ``callback(tick_index)`` runs before each tick (to send commands mid-run). Every tick's
    commands are kept; appends to ``run`` if given."""

    def before_tick(k: int) -> None:
        if callback is not None:
            callback(k)
        if feedback:
            engine.observe_torso(*episode.torso_pose(sim))

    def stopped(_: episode.Episode) -> str | None:
        return "stopped" if not engine.walking else None

    ticks = int(round(seconds * sim.control_hz))
    return episode.run(sim, engine, ticks, until=stopped if until_stopped else None,
                       before_tick=before_tick if callback is not None or feedback else None,
                       keep_commands=True, episode=run)
