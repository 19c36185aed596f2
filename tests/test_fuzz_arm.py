"""The Arm interface, fuzzed: random command sequences (NaN, inf, huge, wrong lengths and types,
after close, from two threads) never send a goal past a joint limit or one that puts the tool
below the board, and never raise anything but the project's own errors."""

from __future__ import annotations

import math
import threading

import numpy as np
import pytest
from fuzzing import examples, tally
from hypothesis import given
from hypothesis import strategies as st

from rexarm_sim.arm import Arm, Feedback, make_arm
from rexarm_sim.arm.guard import BOARD_MARGIN_M, board_top_z_m, tool_lowest_z_m
from rexarm_sim.errors import CommandError, RexarmError
from rexarm_sim.kinematics import ik
from rexarm_sim.robot import JOINTS, LOWER_RAD, UPPER_RAD

N = len(JOINTS)
FLOOR_M = board_top_z_m() - BOARD_MARGIN_M


class RecordingArm(Arm):
    """A backend that only records what the interface lets through."""

    backend = "recording"

    def __init__(self) -> None:
        self.goals: list[tuple[np.ndarray, np.ndarray]] = []
        self.speeds: list[np.ndarray] = []
        self.limits: list[np.ndarray] = []
        self.t = 0.0

    def _write_goals(self, idx, q_rad):
        self.goals.append((np.array(idx), np.array(q_rad)))

    def _write_speeds(self, idx, speed_rad_s):
        self.speeds.append(np.array(speed_rad_s))

    def _write_torque_limits(self, idx, fraction):
        self.limits.append(np.array(fraction))

    def _write_torque_enable(self, enabled):
        pass

    def feedback(self):
        z = np.zeros(N)
        return Feedback(self.t, z, z, z)

    def now(self):
        return self.t

    def _wait(self, duration_s):
        assert math.isfinite(duration_s) and 0 < duration_s
        self.t += duration_s


def _check_sent(arm: RecordingArm) -> None:
    for idx, q in arm.goals:
        assert np.all(np.isfinite(q))
        assert np.all(q >= LOWER_RAD[idx] - 1e-9) and np.all(q <= UPPER_RAD[idx] + 1e-9), (idx, q)
        if len(idx) >= 6:
            assert tool_lowest_z_m(q[:6]) >= FLOOR_M
    for v in arm.speeds:
        assert np.all(np.isfinite(v)) and np.all(v > 0)
    for f in arm.limits:
        assert np.all(f >= 0) and np.all(f <= 1)


NUMBER = st.one_of(
    st.floats(), st.floats(-4, 4), st.floats(-1e300, 1e300), st.integers(-10**400, 10**400), st.integers(-3, 3),
    st.sampled_from([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e-320, np.float32(1.5), np.int64(2), True]),
)
VECTOR = st.one_of(
    st.lists(NUMBER, min_size=0, max_size=9),
    st.lists(st.floats(-3.2, 3.2), min_size=6, max_size=7),  # plausible, often past a limit or into the board
    st.lists(st.floats(-3.2, 3.2), min_size=6, max_size=7).map(np.array),
    st.sampled_from([None, "abc", "1 2 3", b"\x00", {"base": 1}, [[1, 2], [3]], [[0.0] * 6], [1j] * 6, object()]),
    NUMBER,
)
COMMAND = st.one_of(
    st.tuples(st.sampled_from(["set_positions", "set_speeds", "set_torque_limits"]), VECTOR),
    st.tuples(st.sampled_from(["set_gripper", "wait", "wait_until"]), NUMBER | st.sampled_from([None, "1", [1.0]])),
    st.tuples(st.sampled_from(["open_gripper", "close_gripper", "enable_torque", "disable_torque", "feedback", "close"]), st.none()),
)


def _call(arm: Arm, name: str, arg: object) -> str:
    try:
        getattr(arm, name)(*(() if arg is None and name not in ("set_positions", "set_speeds", "set_torque_limits",
                                                                 "set_gripper", "wait", "wait_until") else (arg,)))
    except RexarmError:
        return "refused"
    return "done"


@examples(600)
@given(st.lists(COMMAND, min_size=1, max_size=8))
def test_no_command_sequence_sends_a_goal_past_a_limit_or_below_the_board(commands):
    arm = RecordingArm()
    for name, arg in commands:
        tally("arm interface (hypothesis sequences)", _call(arm, name, arg))
    _check_sent(arm)
    tally("arm interface (hypothesis sequences)", "sequences")


_SPECIAL = np.array([math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, 1e-320])
_METHODS = ("set_positions", "set_speeds", "set_torque_limits", "set_gripper", "wait", "wait_until",
            "open_gripper", "close_gripper", "enable_torque", "disable_torque", "feedback", "close")


def _random_arg(rng: np.random.Generator, name: str) -> object:
    """Cheap draws for the bulk run: mostly plausible vectors, one value in ten special."""
    if name in _METHODS[6:]:
        return None
    n = 1 if name in ("set_gripper", "wait", "wait_until") else rng.choice([6, 7, 6, 7, 0, 5, 8])
    v = rng.uniform(-3.2, 3.2, n)
    v[rng.random(n) < 0.1] = rng.choice(_SPECIAL)
    kind = rng.integers(10)
    if n == 1:
        return float(v[0]) if kind else int(rng.integers(-10**6, 10**6)) * 10**400
    return v if kind > 2 else v.tolist() if kind else [str(x) for x in v] if kind == 1 else v.reshape(1, -1)


@examples(100)
@given(seed=st.integers(0, 2**32 - 1))
def test_ten_thousand_random_sequences_send_only_legal_goals(seed):
    """100 sequences per example from a seeded generator: 10,000 in CI at a fraction of the cost."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        arm = RecordingArm()
        for _ in range(rng.integers(1, 9)):
            name = _METHODS[rng.integers(len(_METHODS))]
            tally("arm interface (seeded sequences)", _call(arm, name, _random_arg(rng, name)))
        _check_sent(arm)
        tally("arm interface (seeded sequences)", "sequences")


@examples(150)
@given(st.lists(COMMAND, min_size=2, max_size=16))
def test_two_threads_commanding_one_arm_send_only_legal_goals(commands):
    arm = RecordingArm()
    errors: list[BaseException] = []

    def worker(part):
        try:
            for name, arg in part:
                _call(arm, name, arg)
        except BaseException as e:  # noqa: BLE001 (anything but the project's error fails the test)
            errors.append(e)

    threads = [threading.Thread(target=worker, args=(commands[k::2],)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    _check_sent(arm)
    tally("arm interface (two threads)", "sequences")


@pytest.fixture(scope="module")
def sim_arm():
    arm = make_arm("sim")
    yield arm
    arm.close()


@examples(200)
@given(st.lists(COMMAND, min_size=1, max_size=6))
def test_the_sim_backend_takes_the_same_sequences(sim_arm, commands):
    """On the twin, with every wait cut to at most 20 ms (the interface check is the point)."""
    sim_arm.enable_torque()
    for name, arg in commands:
        if name in ("wait", "wait_until") and isinstance(arg, (int, float)) and not isinstance(arg, bool) and abs(arg) < 1e300:
            arg = min(float(arg), 0.02) if name == "wait" else sim_arm.now() + min(max(float(arg) - sim_arm.now(), 0), 0.02)
        tally("arm interface (sim backend)", _call(sim_arm, name, arg))
        lo, hi = LOWER_RAD, UPPER_RAD
        g = sim_arm.goals()
        assert np.all(g >= lo - 1e-9) and np.all(g <= hi + 1e-9)
        assert tool_lowest_z_m(g[:6]) >= FLOOR_M


def test_a_goal_into_the_board_is_refused_with_a_clear_error():
    arm = RecordingArm()
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    T[:3, 3] = [0.2, 0.0, -0.03]  # TCP 30 mm into the board: finger tips 50 mm
    q = ik(T)[0]
    with pytest.raises(CommandError, match=r"set_positions: the goal puts the tool 5\d\.\d mm below the board surface "
                                           r"\(accepted: at most 10 mm below\)"):
        arm.set_positions(q)
    assert arm.goals == []
    T[2, 3] = 0.019 + 0.02  # a block held at its centre, its bottom face on the board
    arm.set_positions(ik(T)[0])
    assert len(arm.goals) == 1


def test_waits_that_would_hang_or_crash_a_backend_are_refused():
    arm = RecordingArm()
    for bad in (math.nan, math.inf, -math.inf, None, "1", 1e9):
        with pytest.raises(CommandError, match="wait"):
            arm.wait(bad)
    arm.wait(-1.0)  # in the past: returns at once
    arm.wait_until(-5.0)
    assert arm.t == 0.0
