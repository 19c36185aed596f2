"""Each task as a ``dm_env.Environment``, for learning code.

Observation: the simulated Kinect's frame (``rgb`` (480, 640, 3) uint8, ``depth_raw``
(480, 640) uint16 11-bit, 2047 = no data) and the servos' feedback (``joint_positions`` [rad],
``joint_speeds`` [rad/s], ``joint_loads`` [fraction of stall torque], robot.JOINTS order).
Action: 7 joint targets [rad] (6 arm joints + gripper) written as goal positions through
the arm backend (``backend``, default "sim"; "hw": the Dynamixel bridge on a virtual bus of
the same twin) (clipped to the joint limits, rounded to encoder ticks; moving speed at the course's
default 0.25 of maximum), then ``control_period_s`` (0.05 s, the seed's sample period, section
III) of simulated time passes. Reward: the increment of the ground-truth score
(scoring.score_ground_truth) over the step. The episode ends by termination on success, or by
truncation at the task's time limit (simulated seconds).

Episode k after construction starts from ``spec.start(seed + k)``, so a seed fixes the whole
sequence of starts.
"""

from __future__ import annotations

from pathlib import Path

import dm_env
import numpy as np
from dm_env import specs

from ..arm import Arm, make_twin_arm
from ..camera.base import DEPTH_INVALID, FRAME_SHAPE
from ..camera.sim import SimKinect
from ..robot import JOINTS, LOWER_RAD, UPPER_RAD
from ..workcell import BLOCK_SIZE_M
from .fixtures import build_twin
from .scoring import score_ground_truth
from .spec import TaskSpec, load_task
from .types import RunLog, ScoreResult, StartState

__all__ = ["TaskEnv", "make_env", "CONTROL_PERIOD_S"]

#: Control period [s]: the seed's trajectory sample period (section III), of simulated time.
CONTROL_PERIOD_S = 0.05
#: A block is in the air (lifted) when its bottom face is this far from every resting height
#: (the board, one block up, ...) [m] [interpretation: more than sliding jitter].
_LIFT_M = 0.005


class TaskEnv(dm_env.Environment):
    """One task of tasks/ in the twin, stepped at the control period."""

    def __init__(self, spec: TaskSpec, seed: int = 0, *, control_period_s: float = CONTROL_PERIOD_S,
                 camera_noise: bool = True, backend: str = "sim") -> None:
        self.spec = spec
        self.backend = backend
        self.seed = int(seed)
        self.control_period_s = float(control_period_s)
        self.camera_noise = camera_noise
        self._episode = 0
        self._twin = None
        self._camera: SimKinect | None = None
        self._arm: Arm | None = None
        self._reset_next = True
        self.start_state: StartState | None = None
        self.log = RunLog()
        self.result: ScoreResult | None = None

    # --- specs ----------------------------------------------------------------------------
    def observation_spec(self) -> dict[str, specs.Array]:
        h, w = FRAME_SHAPE
        n = len(JOINTS)
        return {
            "rgb": specs.BoundedArray((h, w, 3), np.uint8, 0, 255, name="rgb"),
            "depth_raw": specs.BoundedArray((h, w), np.uint16, 0, DEPTH_INVALID, name="depth_raw"),
            "joint_positions": specs.Array((n,), np.float64, name="joint_positions"),
            "joint_speeds": specs.Array((n,), np.float64, name="joint_speeds"),
            "joint_loads": specs.Array((n,), np.float64, name="joint_loads"),
        }

    def action_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((len(JOINTS),), np.float64, LOWER_RAD.copy(), UPPER_RAD.copy(), name="joint_targets_rad")

    def reward_spec(self) -> specs.Array:
        return specs.Array((), np.float64, name="reward")

    def discount_spec(self) -> specs.BoundedArray:
        return specs.BoundedArray((), np.float64, 0.0, 1.0, name="discount")

    # --- episodes -------------------------------------------------------------------------
    def reset(self) -> dm_env.TimeStep:
        self._close_sim()
        self.start_state = self.spec.start(self.seed + self._episode)
        self._episode += 1
        self._twin = build_twin(self.start_state)
        self._arm = make_twin_arm(self.backend, self._twin)
        self._camera = SimKinect(self._twin, noise=self.camera_noise, distortion=self.camera_noise, seed=self.seed + self._episode)
        self._t0 = self._twin.time_s
        self._rest_xy = self._moved_column_bottom()
        self.log = RunLog(slid_path_m=[self._rest_xy.copy()] if self.start_state.path_m else [])
        self.result = score_ground_truth(self.spec, self.start_state, self._twin, self.log)
        self._reset_next = False
        return dm_env.restart(self._observe())

    def step(self, action: np.ndarray) -> dm_env.TimeStep:
        if self._reset_next:
            return self.reset()
        assert self._arm is not None and self._twin is not None and self.start_state is not None
        # Shape and dtype are checked here; the values are clipped to the limits by the Arm.
        specs.Array((len(JOINTS),), np.float64).validate(np.asarray(action, dtype=np.float64))
        self._arm.set_positions(np.asarray(action, dtype=float))
        self._arm.wait(self.control_period_s)
        self._track()
        before = self.result.score if self.result else 0.0
        self.log.sim_time_s = self._twin.time_s - self._t0
        self.result = score_ground_truth(self.spec, self.start_state, self._twin, self.log)
        reward = float(self.result.score - before)
        obs = self._observe()
        if self.result.success:
            self._reset_next = True
            return dm_env.termination(reward, obs)
        if self.log.sim_time_s >= self.spec.time_limit_s - 1e-9:
            self._reset_next = True
            return dm_env.truncation(reward, obs)
        return dm_env.transition(reward, obs)

    def close(self) -> None:
        self._close_sim()

    @property
    def twin(self):  # noqa: ANN201  (Twin | None)
        """The simulator behind the episode (ground truth, for tests and tools; an agent
        should see only the observations)."""
        return self._twin

    @property
    def arm(self) -> Arm | None:
        return self._arm

    # --- internals ------------------------------------------------------------------------
    def _observe(self) -> dict[str, np.ndarray]:
        assert self._camera is not None and self._arm is not None
        frame = self._camera.grab()
        fb = self._arm.feedback()
        return {
            "rgb": frame.rgb,
            "depth_raw": frame.depth_raw,
            "joint_positions": np.asarray(fb.positions_rad, dtype=np.float64),
            "joint_speeds": np.asarray(fb.speeds_rad_s, dtype=np.float64),
            "joint_loads": np.asarray(fb.loads, dtype=np.float64),
        }

    def _moved_column_bottom(self) -> np.ndarray:
        """(x, y) [m] of the start's lowest block (block mover: the block or stack that slides)."""
        assert self._twin is not None and self.start_state is not None
        i = min(range(len(self.start_state.layout.blocks)), key=lambda k: self.start_state.layout.blocks[k].level)
        return self._twin.body_pose(f"block{i}")[:2, 3].copy()

    def _track(self) -> None:
        """Ground truth for the log: blocks in the air count as lifted (log.picked); the block
        mover's column is sampled into log.slid_path_m."""
        assert self._twin is not None and self.start_state is not None
        for i, b in enumerate(self.start_state.layout.blocks):
            z = self._twin.body_pose(f"block{i}")[2, 3] - BLOCK_SIZE_M / 2  # bottom face
            rest = round(z / BLOCK_SIZE_M) * BLOCK_SIZE_M
            if abs(z - rest) > _LIFT_M and b.colour not in self.log.picked:
                self.log.picked.append(b.colour)
        if self.start_state.path_m:
            self.log.slid_path_m.append(self._moved_column_bottom())

    def _close_sim(self) -> None:
        if self._camera is not None:
            self._camera.close()
        if self._arm is not None:  # the hw backend's bus thread stops with it
            self._arm.close()
        self._camera = self._arm = self._twin = None


def make_env(task_path: str | Path, seed: int = 0, *, time_limit_s: float | None = None, camera_noise: bool = True,
             backend: str = "sim") -> TaskEnv:
    """The task file at ``task_path`` as a dm_env environment; ``time_limit_s`` overrides the
    file's limit (e.g. short episodes); ``camera_noise=False`` renders ideal frames (no sensor
    noise, no lens distortion); ``backend`` names the arm backend (arm.make_twin_arm)."""
    spec = load_task(task_path)
    if time_limit_s is not None:
        spec = spec.with_time_limit(time_limit_s)
    return TaskEnv(spec, seed, camera_noise=camera_noise, backend=backend)
