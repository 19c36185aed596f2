"""FK/IK properties over random in-limit configurations, and every IK error path."""

import math

import numpy as np
import pytest

from rexarm_sim.errors import KinematicsError, UnreachableError
from rexarm_sim.kinematics import fk, fk_frames, fk_frames_many, fk_many, ik, pose_error, wrap_angle
from rexarm_sim.robot import L0_M, L1_M, L2_M, L3_M, LOWER_RAD, UPPER_RAD

N_RANDOM = 1000


@pytest.fixture(scope="module")
def random_q():
    rng = np.random.default_rng(550)
    return rng.uniform(LOWER_RAD[:6], UPPER_RAD[:6], size=(N_RANDOM, 6))


def test_zero_is_straight_up():
    T = fk(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0, 0, L0_M + L1_M + L2_M + L3_M], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_wrist_centre_is_where_axes_4_5_6_meet(random_q):
    for q in random_q[:50]:
        f = fk_frames(q)
        np.testing.assert_allclose(f[4][:3, 3], f[5][:3, 3], atol=1e-12)
        np.testing.assert_allclose(f[6][:3, 3] - L3_M * f[6][:3, 2], f[4][:3, 3], atol=1e-12)


def test_ik_of_fk_contains_q_and_every_solution_reproduces_the_pose(random_q):
    worst_pos = worst_rot = worst_miss = 0.0
    for q in random_q:
        T = fk(q)
        sols = ik(T)
        assert 1 <= len(sols) <= 8
        worst_miss = max(worst_miss, min(float(np.max(np.abs(wrap_angle(s - q)))) for s in sols))
        for s in sols:
            assert np.all(s >= LOWER_RAD[:6]) and np.all(s <= UPPER_RAD[:6])
            dp, dr = pose_error(fk(s), T)
            worst_pos, worst_rot = max(worst_pos, dp), max(worst_rot, dr)
    assert worst_miss < 1e-6
    assert worst_pos < 1e-6
    assert worst_rot < 1e-6


def test_nearest_first_puts_current_configuration_first(random_q):
    for q in random_q[:200]:
        sols = ik(fk(q), q)
        assert np.max(np.abs(wrap_angle(sols[0] - q))) < 1e-6
        d = [np.sum(np.abs(s - q)) for s in sols]  # joint travel: no joint turns across +-180 deg
        assert d == sorted(d)


def test_generic_pose_has_eight_branches_without_limits():
    q = np.radians([20, 30, 40, 10, 50, 20])
    inf = np.full(6, 10.0)
    sols = ik(fk(q), lower_rad=-inf, upper_rad=inf)
    assert len(sols) == 8


def test_singular_straight_up_keeps_current_base_and_wrist():
    q = np.zeros(6)
    q[0] = 0.3
    q[3] = -0.2
    q[5] = 0.2  # q4 + q6 is what the pose fixes at q5 = 0
    sols = ik(fk(q), q)
    assert np.max(np.abs(wrap_angle(sols[0] - q))) < 1e-9


def test_out_of_reach_says_by_how_much():
    T = np.eye(4)
    T[:3, 3] = [0.6, 0.0, 0.1]
    with pytest.raises(UnreachableError, match=r"beyond the arm's reach") as e:
        ik(T)
    assert "mm" in str(e.value)


def test_inside_minimum_reach():
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, L0_M + L3_M]  # wrist centre on the shoulder axis
    with pytest.raises(UnreachableError, match="inside the arm's minimum reach"):
        ik(T)


def test_limits_excluding_every_branch_name_the_joint():
    q = np.radians([0, 0, 120, 0, 30, 0])  # |elbow| = 120 deg: both elbow branches out of limits
    with pytest.raises(UnreachableError, match=r"the limits of elbow exclude every IK branch"):
        ik(fk(q))


@pytest.mark.parametrize("bad", [np.zeros(5), np.full(6, np.nan)])
def test_fk_rejects_bad_input(bad):
    with pytest.raises(KinematicsError):
        fk(bad)


def test_fk_frames_up_to_a_frame_are_the_full_chains_first_frames(random_q):
    for q in random_q[:20]:
        part, full = fk_frames(q, last=4), fk_frames(q)
        assert len(part) == 5
        assert all(a.tobytes() == b.tobytes() for a, b in zip(part, full))


def test_fk_many_is_fk_row_by_row_bit_for_bit(random_q):
    # planning's clearance checks decide on these values: the batch must not move a decision
    T = fk_many(random_q[:200])
    assert T.shape == (200, 4, 4)
    for q, T_q in zip(random_q[:200], T):
        assert T_q.tobytes() == fk(q).tobytes()


def test_fk_frames_many_is_fk_frames_row_by_row_bit_for_bit(random_q):
    F, F4 = fk_frames_many(random_q[:200]), fk_frames_many(random_q[:50], last=4)
    assert F.shape == (200, 7, 4, 4) and F4.shape == (50, 5, 4, 4)
    for q, frames in zip(random_q[:200], F):
        assert all(a.tobytes() == b.tobytes() for a, b in zip(frames, fk_frames(q)))
    for q, frames in zip(random_q[:50], F4):
        assert all(a.tobytes() == b.tobytes() for a, b in zip(frames, fk_frames(q, last=4)))


@pytest.mark.parametrize("bad", [np.zeros(6), np.zeros((3, 5)), np.full((2, 6), np.nan)])
def test_fk_many_rejects_bad_input(bad):
    with pytest.raises(KinematicsError):
        fk_many(bad)


def test_ik_rejects_bad_pose():
    with pytest.raises(KinematicsError, match="4x4"):
        ik(np.eye(3))
    T = np.eye(4)
    T[0, 3] = math.inf
    with pytest.raises(KinematicsError):
        ik(T)
