"""Reference walking engine for the NAO H25 V4: it stands in for NAOqi's ``ALMotion.moveTo`` / ``move``.

Pure numpy/scipy (no ROS, no pybullet): goals in, joint angles out, one control tick at a time.

* ``engine.WalkEngine`` - the API: ``move_to(x, y, theta)``, ``move(vx, vy, wz)``, ``stop()``,
  ``move_init()``, ``step()`` (the 26 joint angles for the next tick), ``walking``.
* ``params.WalkParameters`` - every tunable number, with NAOqi's gait-parameter names and defaults.
* ``goals`` - what the engine walks toward: ``MoveTo``, ``Velocity``, ``Stop``.
* ``plan.FootstepPlan`` - the feet, the footsteps ahead, the ZMP reference through them, re-planning
  for a new goal (the step in the air is kept).
* ``posture.PostureSolver`` - joint angles for the feet and a CoM target (upright torso, Newton steps
  on its position, closed-form leg IK).
* ``multibody.ZmpCorrection`` - the multibody ZMP predicted along the plan minus the cart-table's,
  subtracted from the reference the preview controller tracks.
* ``arms.ArmSwing`` - the arms swinging opposite to the legs (``arm_swing``).
* ``feedback.OdometryFeedback`` - a ``moveTo`` goal fixed in the measured world frame (``odometry_feedback``).
* ``preview.PreviewController`` - ZMP preview control of the cart-table model (Kajita et al. 2003):
  jerk input, ZMP-error integral, gains from the discrete Riccati equation.
* ``footsteps`` - ground-plane poses, ALMotion's footstep clipping, the planners for a goal pose and
  for a velocity.
* ``trajectory`` - ZMP reference through the footsteps (cubic blends in double support) and the
  swing-foot trajectory (zero velocity at lift-off and touch-down).
* ``kinematics`` - forward kinematics and CoM from the facts table, closed-form leg IK with the
  shared HipYawPitch.
* ``runner`` - drive an in-process ``NaoSim`` with an engine through ``nao_cpg.episode.run`` (odometry
  feedback, ending when the engine stands again); replays of recorded commands are ``nao_cpg.episode``'s.
"""
from nao_cpg.walk.engine import WalkEngine, WalkState
from nao_cpg.walk.footsteps import Footstep, Pose2D
from nao_cpg.walk.params import WalkParameters
from nao_cpg.walk.preview import PreviewController

__all__ = ["WalkEngine", "WalkState", "WalkParameters", "PreviewController", "Footstep", "Pose2D"]
