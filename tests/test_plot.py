"""`rexarm plot-trajectories`: the seed's Figs 2-4 from twin runs. What the figures show holds in
the runs themselves: with planning every joint arrives together and accelerates gently; without
it the joints arrive apart, each at v_max, with far larger accelerations."""

from __future__ import annotations

import numpy as np
import pytest

from rexarm_sim.cli import main
from rexarm_sim.cli.plot import GOAL_Q_RAD, HIGH_RAD_S, run_move

PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def high():
    return run_move(HIGH_RAD_S, True), run_move(HIGH_RAD_S, False)


def test_planned_joints_arrive_together_unplanned_apart(high):
    planned, unplanned = high
    for r in high:
        assert np.abs(r.q_rad[-1] - GOAL_Q_RAD).max() < np.radians(2.0), r.label
        assert not np.isnan(r.arrival_s()[np.abs(GOAL_Q_RAD) > 0]).any(), r.label
    spread = [np.nanmax(r.arrival_s()) - np.nanmin(r.arrival_s()) for r in high]
    assert spread[0] <= 0.1, spread  # one sample period
    assert spread[1] > 0.4, spread  # wrist1 (0.5 rad) arrives long before base (1 rad)


def test_unplanned_runs_at_v_max_with_larger_accelerations(high):
    planned, unplanned = high
    moving = np.abs(GOAL_Q_RAD) > 0
    assert np.abs(planned.qd_rad_s).max() <= HIGH_RAD_S * 1.1  # the fastest joint peaks at v_max
    cruise = np.abs(unplanned.qd_rad_s[(unplanned.t_s > 0.3) & (unplanned.t_s < 0.6)][:, moving])
    assert np.allclose(cruise, HIGH_RAD_S, rtol=0.1), cruise
    assert unplanned.peak_accel_rad_s2() > 3 * planned.peak_accel_rad_s2()


def test_cli_writes_three_pngs(tmp_path, capsys):
    out = tmp_path / "figs"
    assert main(["plot-trajectories", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == ["fig2_end_effector.png", "fig3_joint_speeds.png", "fig4_joint_angles.png"]
    for p in out.iterdir():
        assert p.read_bytes()[:8] == PNG and p.stat().st_size > 20_000, p
    text = capsys.readouterr().out
    assert text.startswith("backend: sim") and text.count("rad/s ") >= 4


@pytest.mark.parametrize("args", [["--low", "0.9", "--high", "0.3"], ["--low", "0"]])
def test_bad_speeds_are_one_line(tmp_path, capsys, args):
    assert main(["plot-trajectories", str(tmp_path / "f"), *args]) == 2
    assert "0 < low < high" in capsys.readouterr().err
    assert not (tmp_path / "f").exists()
