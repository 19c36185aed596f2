"""Physical checks of the twin, run by both the benchmarks (which print them) and the tests
(which assert on them), so every figure reported comes from one implementation.

- agreement(): DH fk vs the MJCF tcp site vs the URDF tcp link, and IK round trips;
- table2(): the seed's Table II experiment (IK to eight poses, gripper down, measure sag);
- grip_slip(): grasp a cube, swing it at full speed, measure how far it slides in the gripper;
- stack_creep(): how far a tall column drifts standing still, and the physics step's cost;
- push_shear(): how far a pushed 3-stack's upper blocks slip on its bottom one.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import mujoco
import numpy as np

from .arm.base import MAX_SPEED_RAD_S
from .arm.sim import SimArm
from .control.follow import move_to
from .kinematics import fk, ik, pose_error, wrap_angle
from .plant import Plant
from .robot import ARM_JOINTS, LOWER_RAD, UPPER_RAD
from .twin import Block, Twin
from .workcell import BLOCK_SIZE_M, ROBOT_URDF

__all__ = ["Agreement", "agreement", "SEED_TABLE_II", "R_DOWN", "pose_down", "table2", "grip_slip", "stack_creep", "push_shear"]

#: R_x(pi): the gripper pointing straight down (seed eq. 14).
R_DOWN = np.diag([1.0, -1.0, -1.0])

#: Seed Table II: designated and reached (x, y, z) [mm] of the real arm.
SEED_TABLE_II = (
    ((130, 130, 100), (125.78, 140.04, 95.36)),
    ((-80, 145, 80), (-83.68, 147.77, 77.35)),
    ((-150, -60, 30), (-140.53, -59.57, 25.29)),
    ((60, -180, 50), (74.45, -173.91, 43.79)),
    ((145, -80, 40), (142.81, -75.55, 37.62)),
    ((170, 100, 60), (164.58, 107.45, 57.39)),
    ((-100, 20, 120), (-99.29, 15.89, 117.46)),
    ((-150, -120, 70), (-151.47, -125.27, 65.96)),
)


def pose_down(xyz_m: tuple[float, float, float] | np.ndarray) -> np.ndarray:
    """T_world_tcp at xyz [m] with the gripper pointing down."""
    T = np.eye(4)
    T[:3, :3] = R_DOWN
    T[:3, 3] = xyz_m
    return T


@dataclass(frozen=True)
class Agreement:
    samples: int
    mjcf_m: float
    mjcf_rad: float
    urdf_m: float
    urdf_rad: float
    ik_miss_rad: float  # max over samples of min over solutions |ik(fk(q)) - q|
    ik_pose_m: float  # max position error of any returned solution
    ik_pose_rad: float
    ik_solutions: dict[int, int]  # how many poses had n in-limit solutions


def agreement(samples: int = 1000, seed: int = 6) -> Agreement:
    """Max disagreement between DH fk, the MJCF tcp site and the URDF tcp link."""
    import yourdfpy  # only needed here

    twin = Twin()
    m, d = twin.model, twin.data
    robot = yourdfpy.URDF.load(str(ROBOT_URDF), load_meshes=False)
    rng = np.random.default_rng(seed)
    worst = dict.fromkeys(("mjcf_m", "mjcf_rad", "urdf_m", "urdf_rad", "miss", "pos", "rot"), 0.0)
    counts: dict[int, int] = {}
    for q in rng.uniform(LOWER_RAD[:6], UPPER_RAD[:6], size=(samples, 6)):
        T = fk(q)
        d.qpos[twin.qpos_adr[:6]] = q
        mujoco.mj_kinematics(m, d)
        robot.update_cfg(dict(zip(ARM_JOINTS, q)))
        for key, Tx in (("mjcf", twin.tcp_pose()), ("urdf", robot.get_transform("tcp", "world"))):
            dp, dr = pose_error(Tx, T)
            worst[key + "_m"] = max(worst[key + "_m"], dp)
            worst[key + "_rad"] = max(worst[key + "_rad"], dr)
        sols = ik(T)
        counts[len(sols)] = counts.get(len(sols), 0) + 1
        worst["miss"] = max(worst["miss"], min(float(np.max(np.abs(wrap_angle(s - q)))) for s in sols))
        for s in sols:
            dp, dr = pose_error(fk(s), T)
            worst["pos"], worst["rot"] = max(worst["pos"], dp), max(worst["rot"], dr)
    return Agreement(
        samples, worst["mjcf_m"], worst["mjcf_rad"], worst["urdf_m"], worst["urdf_rad"],
        worst["miss"], worst["pos"], worst["rot"], dict(sorted(counts.items())),
    )


def table2(settle_s: float = 3.0, speed_rad_s: float = np.radians(60.0), plant: Plant | None = None) -> list[dict]:
    """Seed Table II in the twin (built from ``plant``, default nominal), course default torque
    limit and speed; one row per pose."""
    rows = []
    with SimArm(Twin(plant=plant)) as arm:
        for pd, pa_seed in SEED_TABLE_II:
            move_to(arm, pose_down(np.array(pd) / 1000.0), speed_rad_s, settle_s=settle_s)
            pa = arm.twin.tcp_pose()[:3, 3] * 1000.0
            pd_a, ps_a = np.array(pd, float), np.array(pa_seed)
            rows.append(
                {
                    "designated_mm": pd_a,
                    "twin_mm": pa,
                    "seed_mm": ps_a,
                    "twin_err_pct": 100 * float(np.linalg.norm(pa - pd_a) / np.linalg.norm(pd_a)),
                    "seed_err_pct": 100 * float(np.linalg.norm(ps_a - pd_a) / np.linalg.norm(pd_a)),
                }
            )
    return rows


def grip_slip(size_m: float = BLOCK_SIZE_M, pick_xy_m: tuple[float, float] = (0.15, 0.0)) -> dict:
    """Pick a cube from the board, swing it at full speed there and back, measure slip.

    Full speed = torque limit 1.0 and the moving-speed register at its maximum on every arm
    joint: the base swings ~130 deg and wrist3 ~130 deg at the motors' no-load speeds.
    """
    twin = Twin(blocks=[Block("cube", (*pick_xy_m, 0.0), size_m=size_m)])
    x, y = pick_xy_m
    with SimArm(twin) as arm:
        arm.open_gripper()
        move_to(arm, pose_down((x, y, 0.08)), 1.0)
        move_to(arm, pose_down((x, y, 0.024)), 0.5)
        arm.close_gripper()
        arm.wait(1.5)
        gripper_deg = float(np.degrees(arm.feedback().positions_rad[6]))
        move_to(arm, pose_down((x, y, 0.12)), 0.5)
        lifted_m = float(twin.body_pose("cube")[2, 3])

        def cube_in_tcp() -> np.ndarray:
            return (np.linalg.inv(twin.tcp_pose()) @ twin.body_pose("cube"))[:3, 3]

        held = cube_in_tcp()
        arm.set_torque_limits(np.ones(7))
        arm.set_speeds(MAX_SPEED_RAD_S)
        q_pick = arm.feedback().positions_rad[:6]
        q_far = ik(pose_down((-0.1, 0.12, 0.12)), q_pick)[0]
        slip = peak = 0.0
        for goal in (q_far, q_pick):
            arm.set_positions(goal)
            for _ in range(300):
                arm.wait(0.01)
                slip = max(slip, float(np.linalg.norm(cube_in_tcp() - held)))
                peak = max(peak, float(np.max(np.abs(arm.feedback().speeds_rad_s[:6]))))
    return {
        "size_mm": size_m * 1e3,
        "gripper_closed_deg": gripper_deg,
        "lifted_z_m": lifted_m,
        "max_slip_mm": slip * 1e3,
        "peak_joint_speed_rad_s": peak,
        "warnings": twin.warnings(),
    }


def stack_creep(levels: int = 8, settle_s: float = 60.0, seed: int = 0) -> dict:
    """Stand a column of cubes (each a little off the one below, as placed), let it settle
    1 s, then measure how far any cube drifts over settle_s; and the physics step's cost with
    that many blocks, with MuJoCo's noslip pass as configured and with 3 iterations of it."""
    rng = np.random.default_rng(seed)
    blocks = [Block(f"b{i}", (-0.12 + rng.normal(0, 0.002), 0.05 + rng.normal(0, 0.002), i * BLOCK_SIZE_M),
                    rng.normal(0, 0.05)) for i in range(levels)]
    twin = Twin(blocks=blocks)
    names = [b.name for b in blocks]
    twin.step(int(round(1.0 / twin.timestep_s)))
    before = np.array([twin.body_pose(n)[:3, 3] for n in names])
    twin.step(int(round(settle_s / twin.timestep_s)))
    after = np.array([twin.body_pose(n)[:3, 3] for n in names])
    cost = {}
    m, d = twin.model, twin.data
    configured = int(m.opt.noslip_iterations)
    for iters in sorted({configured, 3}):
        m.opt.noslip_iterations = iters
        t0 = time.perf_counter()
        mujoco.mj_step(m, d, 2000)
        cost[iters] = (time.perf_counter() - t0) / 2000 * 1e6
    m.opt.noslip_iterations = configured
    return {
        "levels": levels,
        "drift_mm": float(np.max(np.linalg.norm(after - before, axis=1))) * 1e3,
        "noslip_iterations": configured,
        "step_us": cost,
    }


def push_shear(levels: int = 3, steps: int = 8, step_m: float = 0.025, step_s: float = 0.6) -> dict:
    """Push a column of cubes along x with a rigid board (a mocap box, 40 mm square like a
    gripper board, its lower edge 2 mm over the board) the way control/slide does: a smooth
    step_m stroke in step_s, back off 4 mm, a 0.3 s look, back on; repeat. How far each upper
    cube ends from the bottom one (x, y) [mm], and how far the bottom one went [mm]. The
    contact model alone, without the arm's servos in the loop."""
    half = BLOCK_SIZE_M / 2
    gap = 0.004

    def add_board(spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name="pusher", mocap=True, pos=[-half - gap - 0.003, 0.2, 0.022])
        body.add_geom(name="pusher", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.003, 0.02, 0.02], friction=[1.0, 0.02, 0.001],
                      condim=4, contype=2, conaffinity=1, solref=[0.002, 1.0], solimp=[0.99, 0.999, 0.001, 0.5, 2.0])

    blocks = [Block(f"c{i}", (0.0, 0.2, i * BLOCK_SIZE_M), 0.0) for i in range(levels)]
    twin = Twin(blocks=blocks, extras=[add_board])
    m, d = twin.model, twin.data
    mocap = int(m.body("pusher").mocapid[0])
    dt = twin.timestep_s
    twin.step(int(round(1.0 / dt)))
    start = np.array([twin.body_pose(b.name)[:3, 3] for b in blocks])

    def move(x_from: float, x_to: float, duration_s: float) -> None:  # a smooth (cycloid) line
        n = max(1, int(round(duration_s / dt)))
        for k in range(1, n + 1):
            u = k / n
            d.mocap_pos[mocap, 0] = x_from + (x_to - x_from) * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
            mujoco.mj_step(m, d)

    x = -half - gap - 0.003
    for i in range(steps):
        reach = step_m + (gap if i == 0 else 0.0)  # the first stroke closes the gap too
        move(x, x + reach, step_s)
        x += reach
        twin.step(int(round(0.15 / dt)))
        move(x, x - gap, 0.04)
        twin.step(int(round(0.3 / dt)))
        move(x - gap, x, 0.04)
    end = np.array([twin.body_pose(b.name)[:3, 3] for b in blocks])
    return {
        "levels": levels,
        "pushed_mm": float(end[0, 0] - start[0, 0]) * 1e3,
        "offsets_mm": [tuple(float(v) * 1e3 for v in end[i, :2] - end[0, :2]) for i in range(1, levels)],
    }
