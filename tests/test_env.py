"""Every task as a dm_env.Environment: specs, stepping, reward type, truncation at the time
limit, termination on success with the ground-truth score as the summed reward."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

import dm_env
from rexarm_sim.errors import CommandError

from rexarm_sim.rehearsal.env import CONTROL_PERIOD_S, make_env
from rexarm_sim.robot import JOINTS, LOWER_RAD, UPPER_RAD
from rexarm_sim.workcell import BLOCK_SIZE_M

ROOT = Path(__file__).resolve().parents[1]
TASKS = sorted((ROOT / "tasks").glob("*.toml"))


def _check(env, ts):
    for key, spec in env.observation_spec().items():
        spec.validate(ts.observation[key])
    assert set(ts.observation) == set(env.observation_spec())


@pytest.mark.parametrize("path", TASKS, ids=lambda p: p.name)
def test_env_steps_and_truncates_at_the_time_limit(path):
    limit = 5 * CONTROL_PERIOD_S
    env = make_env(path, seed=2, time_limit_s=limit, camera_noise=False)
    try:
        assert env.action_spec().shape == (len(JOINTS),)
        assert np.allclose(env.action_spec().minimum, LOWER_RAD) and np.allclose(env.action_spec().maximum, UPPER_RAD)
        ts = env.reset()
        assert ts.step_type == dm_env.StepType.FIRST and ts.reward is None
        _check(env, ts)
        first_start = env.start_state
        target = ts.observation["joint_positions"].copy()
        target[0] += 0.2  # turn the base a little
        steps = []
        while True:
            ts = env.step(target)
            _check(env, ts)
            assert isinstance(ts.reward, float) and math.isfinite(ts.reward)
            steps.append(ts)
            if ts.last():
                break
            assert len(steps) < 20
        assert len(steps) == 5, "5 control periods fit the limit"
        assert ts.discount == 1.0, "the time limit truncates, it does not terminate"
        assert ts.observation["joint_positions"][0] > target[0] - 0.2 + 0.01, "the base moved towards its target"
        assert env.log.sim_time_s == pytest.approx(limit, abs=env.twin.timestep_s)
        env.reward_spec().validate(np.float64(ts.reward))
        again = env.step(target)  # after LAST, dm_env's convention: the next step resets
        assert again.step_type == dm_env.StepType.FIRST
        if first_start.layout.blocks != env.start_state.layout.blocks:
            assert env.start_state == env.spec.start(3), "episode k starts from seed + k"
        assert env.twin.warnings() == {}
    finally:
        env.close()


def test_actions_are_clipped_by_the_arm():
    env = make_env(TASKS[0], seed=0, time_limit_s=1.0, camera_noise=False)
    try:
        env.reset()
        # base, wrist1, wrist3 and the gripper past their limits; the arm upright, clear of the board
        wild = np.array([100.0, 0.0, 0.0, 100.0, 0.0, 100.0, 100.0])
        env.step(wild)
        goals = env.arm.goals()
        clipped = wild > 0
        assert np.all(goals <= UPPER_RAD + 1e-9) and np.allclose(goals[clipped], UPPER_RAD[clipped], atol=0.01)
        assert np.allclose(goals[~clipped], 0.0, atol=0.01)
        with pytest.raises(CommandError, match="below the board"):  # the board guard, below the env too
            env.step(np.full(len(JOINTS), 100.0))
        with pytest.raises(ValueError):
            env.step(np.zeros(3))
    finally:
        env.close()


def test_success_terminates_and_rewards_sum_to_the_score():
    """Wacky: put each block into its target pocket (by hand, in the simulator): the step's
    reward is the ground-truth score gained, and success ends the episode with discount 0."""
    env = make_env(ROOT / "tasks" / "wacky_pick_n_place.toml", seed=1, camera_noise=False)
    try:
        ts = env.reset()
        hold = ts.observation["joint_positions"]
        total = sum(env.step(hold).reward for _ in range(2))
        assert total == 0.0
        twin, start = env.twin, env.start_state
        for i, b in enumerate(start.layout.blocks):
            src = min((f for f in start.fixtures if f.role == "source"), key=lambda f: math.hypot(f.x_m - b.x_m, f.y_m - b.y_m))
            tgt = next(f for f in start.fixtures if f.role == "target" and f.pair == src.pair)
            adr = twin.model.jnt_qposadr[twin.model.joint(f"block{i}").id]
            twin.data.qpos[adr : adr + 7] = [tgt.x_m, tgt.y_m, BLOCK_SIZE_M / 2 + 1e-4,
                                             math.cos(tgt.yaw_rad / 2), 0.0, 0.0, math.sin(tgt.yaw_rad / 2)]
        mujoco.mj_forward(twin.model, twin.data)
        ts = env.step(hold)
        assert ts.reward == pytest.approx(150.0) and env.result.success
        assert ts.step_type == dm_env.StepType.LAST and ts.discount == 0.0
    finally:
        env.close()
