"""The walk's tunable numbers, with NAOqi's gait-parameter names and defaults where NAOqi has them."""
from __future__ import annotations

import math
from dataclasses import dataclass

from nao_cpg import model
from nao_cpg.fields import bounded, check, check_bounded, is_number


def _almotion(name: str) -> float:
    entry = model.facts()["walk_defaults_almotion"][name]
    return float(entry["default"] if isinstance(entry, dict) else entry)


@dataclass(frozen=True)
class WalkParameters:
    """Gait parameters of ``WalkEngine`` (SI units). NAOqi's names (``control-walk.html``, the facts'
    ``walk_defaults_almotion``) are given in brackets; "NAOqi default" means ALMotion's move config.

    Footsteps (a step = pose of the swing foot relative to the support foot, as in ALMotion's planner)
        max_step_x : float
            [MaxStepX] farthest forward step (m). Default 0.04 (NAOqi default; NAOqi max 0.08).
        min_step_x : float
            [MinStepX] farthest backward step (m). Default -0.04.
        max_step_y : float
            [MaxStepY] largest lateral foot position (m) relative to the support foot: a sideways step
            moves the outer foot from ``foot_separation`` to at most this. Default 0.14.
        max_step_theta : float
            [MaxStepTheta] largest rotation of a step (rad). Default 0.349 (20 deg).
        foot_separation : float
            [FootSeparation] lateral distance of the feet (ankle to ankle) when standing and walking
            straight (m). Default 0.10.
        min_foot_separation : float
            [MinFootSeparation] the planner never puts the feet laterally closer than this (m).
            Default 0.088.
        step_period_s : float
            Duration of one step, single + double support (s), in NAOqi's [MinStepPeriod,
            MaxStepPeriod] = [0.42, 0.6]. Default 0.42 = NAOqi's default [MaxStepFrequency] 1.0
            (period = MaxStepPeriod + MaxStepFrequency (MinStepPeriod - MaxStepPeriod)); it is what
            makes NAOqi's 0.04 m steps walk 0.095 m/s on the real robot.
        double_support_ratio : float
            Share of a step spent on both feet. Default 1/3 (NAOqi).
        step_height : float
            [StepHeight] swing foot apex above the ground (m). Default 0.02.
        start_lead_s : float
            Before a walk starts, the ZMP reference is held where it is for this long while the
            preview controller already sees the first step coming and starts the CoM moving smoothly
            (s). Default 0.4 (without it the first jerk of the CoM throws the cart-table ZMP 9.6 cm
            to the side opposite the first support foot).
        start_double_support_s, end_double_support_s : float
            Double support that starts and ends a walk, while the ZMP moves from between the feet to
            the first support foot and back (s). Default 0.6 each (NAOqi: "initialized and ended with
            a 0.6 s phase of double support").

    Body
        torso_height : float
            Torso (frame origin) height above the ground while walking (m). Default 0.315 (NAOqi's
            walk posture; knees ~0.83 rad).
        com_height : float or None
            LIPM height ``z_c`` (m). Default 0.25. None: the whole-body CoM height of the walk
            posture computed from the facts (0.269 m at torso height 0.315). The lower model height
            plans a little more sway than the robot needs, which (with the two offsets below) keeps
            the centre of pressure off the outer sole edge in single support.
        zmp_offset_x : float
            Reference ZMP ahead of the ankle, in the support foot frame (m). Default 0.015: towards
            the sole's centre (0.03 m ahead of the ankle), so there is heel left to rock back on.
        zmp_offset_y : float
            Reference ZMP moved toward the other foot (m); less lateral sway. Default 0.012.
            With all three at 0 (the plain LIPM plan) the recorded commands walk, but replaying the
            *measured* angles, or the commands with 0.01 rad of noise or a smooth 0.02 rad error,
            makes this pybullet NAO fall sideways or backwards; with the defaults it walks on
            (sweep of 40 settings, issue 3's closing note).
        sole_sink_m : float
            How deep a sole carrying the whole weight sinks into the ground (m); each sole is commanded
            that much times its planned share of the weight (from the ZMP reference) below the
            ground, so the swing foot lands when planned and the weight moves between the feet as
            planned. Default 0.002: pybullet's soft contact lets a loaded sole of this box NAO sink
            0.5-1.5 mm; without the compensation the swing foot lands 2-3 ticks early, the weight
            bounces between the feet and lateral steps topple the robot.
        move_init_s : float
            Duration of the move from the current posture to the walk posture (``moveInit``) (s).
            Default 1.0.
        arm_swing : bool
            False (default): the arms hold StandInit. True: ShoulderPitch swings opposite to the legs.
        arm_swing_rad_per_m : float
            ShoulderPitch change per metre of foot lead when ``arm_swing`` (rad/m). Default 3.0.
        arm_swing_filter_hz : float
            Natural frequency of the critically damped filter the foot lead passes through before it
            drives the arms (Hz). Default 2.5: a smooth swing, about 0.8 of the lead at the 1.2 Hz gait.
        elbow_swing_ratio : float
            Extra ElbowRoll bend per radian of forward ShoulderPitch swing (the elbow bends as the arm
            comes forward; no change as it goes back). Default 0.5.

    Preview control (Kajita 2003)
        preview_s : float
            Preview horizon (s). Default 1.2 (NAOqi: 0.8 s with its QP; 1.2 s measured to walk here).
        qe, r : float
            Weights of the ZMP error and the jerk increment. Default 1.0 and 1e-6.
        multibody_correction : bool
            Predict the ZMP of the whole multibody robot along the plan (swing-leg accelerations
            included) and subtract its difference to the cart-table ZMP from the reference the
            preview controller tracks (Kajita's two-stage preview control, done one step period at a
            time, one horizon ahead). Default True; without it this pybullet NAO falls within a few
            steps.
        com_iterations : int
            Per tick, how many times the torso x/y is corrected so that the whole-body CoM of the
            commanded posture equals the preview-control CoM (Newton steps with the CoM's
            sensitivity to the torso position; the last tick's torso offset is the first guess).
            Default 1 (residual < 0.1 mm).
    """

    max_step_x: float = bounded(_almotion("MaxStepX"), 0.0, open_low=True)
    min_step_x: float = bounded(_almotion("MinStepX"), None, 0.0)
    max_step_y: float = bounded(_almotion("MaxStepY"))
    max_step_theta: float = bounded(_almotion("MaxStepTheta"), 0.0, math.pi / 2, open_low=True, open_high=True)
    foot_separation: float = bounded(_almotion("FootSeparation"))
    min_foot_separation: float = bounded(_almotion("MinFootSeparation"), 0.0, open_low=True)
    step_period_s: float = bounded(_almotion("MinStepPeriod_s"), 0.0, open_low=True)
    double_support_ratio: float = bounded(1.0 / 3.0, 0.0, 1.0, open_low=True, open_high=True)
    step_height: float = bounded(_almotion("StepHeight"), 0.0, open_low=True)
    start_lead_s: float = bounded(0.4, 0.0)
    start_double_support_s: float = bounded(0.6, 0.0, open_low=True)
    end_double_support_s: float = bounded(0.6, 0.0, open_low=True)
    torso_height: float = bounded(0.315, 0.0, open_low=True)
    com_height: float | None = 0.25
    zmp_offset_x: float = bounded(0.015)
    zmp_offset_y: float = bounded(0.012)
    sole_sink_m: float = bounded(0.002, 0.0)
    move_init_s: float = bounded(1.0, 0.0, open_low=True)
    arm_swing: bool = False
    arm_swing_rad_per_m: float = bounded(3.0)
    arm_swing_filter_hz: float = bounded(2.5, 0.0, 10.0, open_low=True)
    elbow_swing_ratio: float = bounded(0.5, 0.0)
    preview_s: float = bounded(1.2, 0.0, open_low=True)
    qe: float = bounded(1.0, 0.0, open_low=True)
    r: float = bounded(1e-6, 0.0, open_low=True)
    multibody_correction: bool = True
    com_iterations: int = bounded(1, 0, integer=True)

    def __post_init__(self):
        check_bounded(self)
        check(self.com_height is None or (is_number(self.com_height) and math.isfinite(self.com_height)),
              f"com_height must be a finite number or None, got {self.com_height!r}")
        check(self.min_foot_separation <= self.foot_separation <= self.max_step_y,
              "need min_foot_separation <= foot_separation <= max_step_y")

    @property
    def single_support_s(self) -> float:
        return self.step_period_s * (1.0 - self.double_support_ratio)

    @property
    def double_support_s(self) -> float:
        return self.step_period_s * self.double_support_ratio

    def max_velocity(self) -> tuple[float, float, float]:
        """Fastest (vx forward, vy sideways, wz) the steps allow (m/s, m/s, rad/s); backward is
        ``min_step_x / step_period_s``. Sideways and turning move the robot on every second step."""
        t = self.step_period_s
        return (self.max_step_x / t, (self.max_step_y - self.foot_separation) / (2 * t),
                self.max_step_theta / (2 * t))
