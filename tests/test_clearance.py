"""planning/clearance.py: distances from the arm's MJCF geoms to columns and the board, checked
against the model's own numbers and against each other (by configuration, by tcp pose, swept)."""

import math

import mujoco
import numpy as np
import pytest

from rexarm_sim.kinematics import fk
from rexarm_sim.planning.clearance import PARTS, Column, clearance


def _hand_box_bottom_m(q: np.ndarray) -> float:
    """Lowest point of the hand's collision box at q (straight up: its axes are the world's),
    from a fresh MjData of the clearance model."""
    c = clearance()
    d = mujoco.MjData(c.model)
    d.qpos[:6] = q
    mujoco.mj_kinematics(c.model, d)
    (g,) = c.parts["hand"]
    return float(d.geom_xpos[g][2] - c.model.geom_size[g][2])


def test_every_collision_geom_of_the_arm_is_in_exactly_one_part():
    c = clearance()
    m = c.model
    arm = [g for g in range(m.ngeom) if m.geom_group[g] == 3 and m.geom_bodyid[g] != 0]
    owned = [g for p in PARTS for g in c.parts[p]]
    assert len(owned) == len(set(owned))
    assert set(arm) <= set(owned)
    assert len(c.parts["boards"]) >= 2 and c.parts["hand"]


def test_the_hand_above_a_box_is_the_height_difference_away():
    q = np.zeros(6)  # straight up: the hand box's lowest face is level
    bottom = _hand_box_bottom_m(q)
    tcp = fk(q)[:3, 3]
    for gap in (0.01, 0.05):
        box = Column(float(tcp[0]), float(tcp[1]), bottom - gap, bottom_m=0.2, yaw_rad=0.0)
        assert clearance().distance(q, [box], parts=("hand",)) == pytest.approx(gap, abs=1e-6)
        # the same by the tcp pose alone
        assert clearance().distance_at_tcp(fk(q), [box], parts=("hand",)) == pytest.approx(gap, abs=1e-6)


def test_a_column_through_the_forearm_is_a_collision():
    q = np.radians([20.0, 50.0, 60.0, 0.0, 50.0, 0.0])
    c = clearance()
    d = mujoco.MjData(c.model)
    d.qpos[:6] = q
    mujoco.mj_kinematics(c.model, d)
    capsule = [g for g in c.parts["links"] if c.model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE][-1]
    x, y, z = d.geom_xpos[capsule]
    column = Column(float(x), float(y), float(z))
    assert c.distance(q, [column]) <= 0.0
    assert not c.clear(q, [column], 0.001)
    assert c.clear(q, [Column(-float(x), -float(y), float(z))], 0.01)  # the same column behind the base


def test_a_swing_through_a_column_is_refused_and_one_past_it_is_not():
    q0 = np.radians([-60.0, 50.0, 60.0, 0.0, 50.0, 0.0])
    q1 = np.radians([60.0, 50.0, 60.0, 0.0, 50.0, 0.0])
    mid = fk(0.5 * (q0 + q1))[:3, 3]  # the tcp half-way
    column = Column(float(mid[0]), float(mid[1]), float(mid[2]))
    c = clearance()
    assert c.clear(q0, [column], 0.01) and c.clear(q1, [column], 0.01)  # both ends clear ...
    ok, least = c.swept(q0, q1, [column], 0.01)
    assert not ok and least < 0.01  # ... the swing between them is not
    past = Column(float(mid[0]) + 0.1, float(mid[1]), float(mid[2]))  # 100 mm further out
    ok, least = c.swept(q0, q1, [past], 0.01)
    assert ok and least == pytest.approx(0.01)
    # sampled as the per-configuration answer says
    n = int(math.ceil(float(np.max(np.abs(q1 - q0))) / math.radians(3.0))) + 1
    per_sample = min(c.distance(q0 + s * (q1 - q0), [past]) for s in np.linspace(0.0, 1.0, n)[1:])
    assert per_sample >= 0.01


def test_the_board_is_below_the_links_of_an_upright_arm():
    c = clearance()
    assert c.distance(np.zeros(6), board=True, parts=("links",)) > 0.05
    folded = np.radians([0.0, 100.0, 90.0, 0.0, 0.0, 0.0])  # the forearm down into the board
    assert c.distance(folded, board=True, parts=("links",)) < 0.0


def test_the_arm_posed_by_its_dh_frames_and_bounded_by_boxes_agrees_with_mujoco():
    """The geoms' poses from kinematics.py's frames are MuJoCo's own, the board's distance
    taken as their lowest points is mj_geomDistance's, and a clear answer survives the
    bounding-box filter (every pair asked directly)."""
    c = clearance()
    m = c.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(3)
    stack = Column(0.15, 0.05, 0.12)
    for q in rng.uniform(-1.2, 1.2, (5, 6)) * np.array([2.5, 1.0, 1.0, 2.5, 1.0, 2.5]):
        d.qpos[:] = 0.0
        d.qpos[:6] = q
        mujoco.mj_kinematics(m, d)
        arm = np.array([g for p in PARTS for g in c.parts[p]])
        xpos, xmat = c._poses(q[None], arm, False, None)
        assert np.allclose(xpos[0], d.geom_xpos[arm], atol=1e-9) and np.allclose(xmat[0], d.geom_xmat[arm], atol=1e-9)
        lifted = [g for g in c.parts["links"] if g not in c._base_geoms]
        direct = min(mujoco.mj_geomDistance(m, d, int(g), c.board_geom, 1.0, None) for g in lifted)
        assert c.distance(q, board=True, parts=("links",)) == pytest.approx(min(direct, 1.0), abs=1e-6)
        (column,) = c._place([stack])
        c.data.geom_xpos[arm], c.data.geom_xmat[arm] = d.geom_xpos[arm], d.geom_xmat[arm]
        direct = min(mujoco.mj_geomDistance(m, c.data, int(g), column, 1.0, None) for g in arm)
        assert c.distance(q, [stack]) == pytest.approx(min(direct, 1.0), abs=1e-6)
