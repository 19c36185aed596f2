"""``rexarm plot-trajectories OUT_DIR``: the seed's Figs 2-4 from real runs of the twin.

The seed (section III-B) moves the arm with and without trajectory planning at a low and a high
v_max and plots the end-effector path and speed (Fig 2), each joint's speed (Fig 3) and angle
(Fig 4) at the high speed. Here every curve is what the twin's servos did, read back every
0.05 s: *planned* follows the cubic segment of ``trajectory.plan_segment`` sample by sample
(``control.follow``); *unplanned* sends the goal once with every joint's moving speed at v_max,
as the course's first code did, so each joint runs at v_max and stops on arrival.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arm.sim import SimArm
from ..control.follow import follow
from ..errors import FileFormatError
from ..kinematics import fk
from ..robot import ARM_JOINTS
from ..trajectory import SAMPLE_DT_S, plan_segment
from ..twin import Twin

__all__ = ["add_parser", "run", "Run", "run_move", "START_Q_RAD", "GOAL_Q_RAD"]

#: The move: home to the course checkpoint "reach +" (examples/course_waypoints.toml).
START_Q_RAD = np.zeros(len(ARM_JOINTS))
GOAL_Q_RAD = np.array([1.0, 0.8, 1.0, 0.5, 1.0, 0.0])
#: The seed's low and high v_max (it writes "m/s"; they are joint speeds [rad/s]).
LOW_RAD_S, HIGH_RAD_S = 0.3, 0.8
_TAIL_S = 1.0  # read on this long after the planned duration, so both runs come to rest
_ARRIVED_RAD = math.radians(2.0)  # the shoulder sags ~1.1 deg under gravity at rest (twin servo model)


@dataclass(frozen=True)
class Run:
    """One move as the twin did it: t [s] (N,), q and qd (N, 6) [rad, rad/s], tcp xyz (N, 3) [m]."""

    label: str
    planned: bool
    v_max_rad_s: float
    t_s: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    tcp_m: np.ndarray

    def arrival_s(self) -> np.ndarray:
        """Per moving joint: the first time it stays within 2 deg of the goal [s] (NaN if it
        never does, or does not move)."""
        out = np.full(len(ARM_JOINTS), np.nan)
        far = np.abs(self.q_rad - GOAL_Q_RAD) > _ARRIVED_RAD
        moving = np.abs(self.q_rad[0] - GOAL_Q_RAD) > _ARRIVED_RAD
        for j in np.nonzero(moving)[0]:
            idx = np.nonzero(far[:, j])[0]
            k = 0 if len(idx) == 0 else idx[-1] + 1
            if k < len(self.t_s):
                out[j] = self.t_s[k]
        return out

    def tcp_speed_m_s(self) -> np.ndarray:
        return np.linalg.norm(np.gradient(self.tcp_m, self.t_s, axis=0), axis=1)

    def peak_accel_rad_s2(self) -> float:
        return float(np.abs(np.gradient(self.qd_rad_s, self.t_s, axis=0)).max())


def run_move(v_max_rad_s: float, planned: bool, q0: np.ndarray = START_Q_RAD, qf: np.ndarray = GOAL_Q_RAD) -> Run:
    """Drive a fresh twin from q0 to qf, planned or not, and read it back every SAMPLE_DT_S."""
    arm = SimArm(Twin())
    with arm:
        seg = plan_segment(q0, qf, v_max_rad_s)
        follow(arm, plan_segment(arm.feedback().positions_rad[: len(ARM_JOINTS)], q0, LOW_RAD_S))
        arm.wait(0.5)
        t0 = arm.now()
        fbs = [arm.feedback()]
        if planned:
            tail = int(round(_TAIL_S / SAMPLE_DT_S))
            seg_end = t0 + seg.duration_s
            for k in range(1, len(seg)):
                dt = seg.t_s[k] - seg.t_s[k - 1]
                arm.set_speeds(np.abs(seg.q_rad[k] - seg.q_rad[k - 1]) / dt)
                arm.set_positions(seg.q_rad[k])
                arm.wait_until(t0 + seg.t_s[k])
                fbs.append(arm.feedback())
            for k in range(1, tail + 1):
                arm.wait_until(seg_end + k * SAMPLE_DT_S)
                fbs.append(arm.feedback())
        else:
            arm.set_speeds(np.full(len(ARM_JOINTS), v_max_rad_s))
            arm.set_positions(qf)
            n = int(round((seg.duration_s + _TAIL_S) / SAMPLE_DT_S))
            for k in range(1, n + 1):
                arm.wait_until(t0 + k * SAMPLE_DT_S)
                fbs.append(arm.feedback())
    t = np.array([f.t_s for f in fbs]) - t0
    q = np.array([f.positions_rad[: len(ARM_JOINTS)] for f in fbs])
    qd = np.array([f.speeds_rad_s[: len(ARM_JOINTS)] for f in fbs])
    tcp = np.array([fk(qi)[:3, 3] for qi in q])
    label = f"{'planned' if planned else 'unplanned'}, v_max {v_max_rad_s:g} rad/s"
    return Run(label, planned, v_max_rad_s, t, q, qd, tcp)


def _figures(runs: list[Run], high: float, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    style = {(True, False): ("tab:blue", "-"), (True, True): ("tab:blue", "--"),
             (False, False): ("tab:red", "-"), (False, True): ("tab:red", "--")}
    paths = []
    fig = plt.figure(figsize=(11, 4.5))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    axv = fig.add_subplot(1, 2, 2)
    for r in runs:
        c, ls = style[(r.planned, r.v_max_rad_s == high)]
        ax3.plot(*(1e3 * r.tcp_m.T), color=c, ls=ls, label=r.label)
        axv.plot(r.t_s, r.tcp_speed_m_s(), color=c, ls=ls, label=r.label)
    ax3.set(xlabel="x [mm]", ylabel="y [mm]", zlabel="z [mm]", title="end-effector path")
    axv.set(xlabel="t [s]", ylabel="tcp speed [m/s]", title="end-effector speed")
    axv.legend(fontsize=8)
    fig.suptitle("Fig 2: end-effector trajectories and speeds, with and without planning (twin)")
    fig.tight_layout()
    paths.append(out / "fig2_end_effector.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fast = [r for r in runs if r.v_max_rad_s == high]
    for name, title, ylabel, key in (
        ("fig3_joint_speeds.png", f"Fig 3: joint speeds at v_max {high:g} rad/s (twin)", "speed [rad/s]", "qd_rad_s"),
        ("fig4_joint_angles.png", f"Fig 4: joint angles at v_max {high:g} rad/s (twin)", "angle [rad]", "q_rad"),
    ):
        fig, axes = plt.subplots(1, len(fast), figsize=(11, 4), sharey=True, squeeze=False)
        for ax, r in zip(axes[0], fast):
            y = getattr(r, key)
            for j, joint in enumerate(ARM_JOINTS):
                ax.plot(r.t_s, y[:, j], label=joint)
            ax.set(xlabel="t [s]", ylabel=ylabel, title=r.label)
            ax.grid(alpha=0.3)
        axes[0][-1].legend(fontsize=8)
        fig.suptitle(title)
        fig.tight_layout()
        paths.append(out / name)
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot-trajectories", help="the seed's Figs 2-4 (with / without planning) from twin runs, as PNGs")
    p.add_argument("out_dir", help="folder for fig2_end_effector.png, fig3_joint_speeds.png, fig4_joint_angles.png")
    p.add_argument("--low", type=float, default=LOW_RAD_S, help=f"low v_max [rad/s] (default {LOW_RAD_S:g}, the seed's)")
    p.add_argument("--high", type=float, default=HIGH_RAD_S, help=f"high v_max [rad/s] (default {HIGH_RAD_S:g}, the seed's)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if not (0 < args.low < args.high):
        raise FileFormatError(f"--low and --high must satisfy 0 < low < high [rad/s], got {args.low:g}, {args.high:g}")
    out = Path(args.out_dir)
    if not out.parent.resolve().is_dir():
        raise FileFormatError(f"plot-trajectories: folder {out.parent} does not exist")
    print("backend: sim (MuJoCo twin, a fresh one per run)", flush=True)
    runs = [run_move(v, planned) for v in (args.low, args.high) for planned in (True, False)]
    print(f"{'run':<34}{'done_s':>8}{'spread_s':>9}{'peak_tcp_m_s':>13}{'peak_acc_rad_s2':>16}")
    for r in runs:
        arr = r.arrival_s()
        print(f"{r.label:<34}{np.nanmax(arr):>8.2f}{np.nanmax(arr) - np.nanmin(arr):>9.2f}"
              f"{r.tcp_speed_m_s().max():>13.3f}{r.peak_accel_rad_s2():>16.2f}")
    out.mkdir(exist_ok=True)
    for p in _figures(runs, args.high, out):
        print(f"wrote {p}")
    return 0
