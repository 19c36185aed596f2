"""Identification from the seed's Table II: fit plant keys (servo stiffness, a horn offset) to
the real arm's per-pose z sag, with mujoco.sysid.

Each of the eight poses is one sequence: the arm starts at rest on the IK solution (gripper
down), every servo's setpoint on it, and settles under gravity for SETTLE_S; the residual is
the seed's reached z minus the twin's tcp z over the last part of the settle. The parameters
are plant values, named "<joint>.<key>" (FIT_KEYS: ``stiffness_scale`` of the joints that carry
the arm's weight in these poses, the shoulder's ``offset_deg``); the model is built through
``Plant.apply``, the one place a plant is written into a spec, so what is fitted is exactly
what a plant file then reproduces. ``significant`` says which fitted keys the data supports.

``links.mass_scale`` is not fitted with them: a static sag depends on mass / stiffness only,
so scaling every mass and every stiffness alike gives the same sag (not identifiable).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import sysid

from ..arm.sim import DEFAULT_TORQUE_LIMIT
from ..diagnostics import SEED_TABLE_II, pose_down
from ..kinematics import ik
from ..plant import Plant
from ..robot import ARM_JOINTS, JOINTS
from ..workcell import SCENE_XML

__all__ = [
    "FIT_JOINTS",
    "FIT_KEYS",
    "SETTLE_S",
    "Table2Fit",
    "fit",
    "goals",
    "rollout_sag_mm",
    "seed_sag_mm",
    "significant",
]

#: The joints whose servos hold the arm up with the gripper down. Not wrist1 (at 0 in every
#: pose) nor wrist2 (the hand hangs straight down from it: no gravity torque, no sag).
FIT_JOINTS = ("shoulder", "elbow")
#: How long each pose settles from rest on its goal [s], and the window compared at its end
#: (after 0.4 s the tcp creeps < 0.1 mm more).
SETTLE_S = 0.6
WINDOW_S = (0.4, 0.6)
_SAMPLE_S = 0.05
_SENSOR = "table2_tcp"
#: The fitted plant keys, "<joint>.<key>", and their search ranges.
FIT_KEYS: dict[str, tuple[float, float]] = {
    **{f"{j}.stiffness_scale": (0.2, 5.0) for j in FIT_JOINTS},
    "shoulder.offset_deg": (-5.0, 5.0),
}


def goals() -> list[np.ndarray]:
    """The IK goal (6 arm joints [rad]) of each Table II pose, gripper down, each the solution
    nearest the previous one from home, as ``diagnostics.table2`` moves through them."""
    q, out = np.zeros(len(ARM_JOINTS)), []
    for designated, _ in SEED_TABLE_II:
        q = ik(pose_down(np.array(designated) / 1000.0), q)[0]
        out.append(q)
    return out


def seed_sag_mm() -> np.ndarray:
    """The real arm's sag per pose [mm]: designated z - reached z (seed Table II)."""
    return np.array([d[2] - r[2] for d, r in SEED_TABLE_II], dtype=float)


def _plant(params: sysid.ParameterDict, base: Plant) -> Plant:
    """The plant of a parameter vector: parameter "<joint>.<key>" is [joints.<joint>].<key>."""
    values: dict[str, dict[str, float]] = {}
    for name in params.get_non_frozen_parameter_names():
        joint, key = name.split(".")
        values.setdefault(joint, {})[key] = float(params[name].value[0])
    return base.with_values({"joints": values}, source="table2 fit")


def _spec() -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.add_sensor(name=_SENSOR, type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=mujoco.mjtObj.mjOBJ_SITE,
                    objname="tcp")
    return spec


def _compile(plant: Plant, spec: mujoco.MjSpec) -> mujoco.MjModel:
    """The scene as the plant makes it, servos at the course's torque limit (as SimArm sets)."""
    s = spec.copy()
    plant.apply(s)
    m = s.compile()
    m.actuator_forcerange[:] *= DEFAULT_TORQUE_LIMIT
    return m


def _initial_state(m: mujoco.MjModel, q_arm: np.ndarray) -> np.ndarray:
    d = mujoco.MjData(m)
    q = np.append(q_arm, 0.0)  # gripper open
    for j, v in zip(JOINTS, q):
        d.qpos[m.jnt_qposadr[m.joint(j).id]] = v
        d.act[m.actuator_actadr[m.actuator(j).id]] = v  # each servo's setpoint on its goal
    return sysid.create_initial_state(m, d.qpos.copy(), np.zeros(m.nv), d.act.copy())


def _sequences(base: Plant, spec: mujoco.MjSpec, sag_mm: np.ndarray) -> sysid.ModelSequences:
    """One sequence per pose; the measured tcp z is the designated z less ``sag_mm``."""
    m = _compile(base, spec)
    dt = m.opt.timestep
    n = round(SETTLE_S / dt) + 1
    t_ctrl = np.arange(n) * dt
    t_meas = np.arange(WINDOW_S[0], WINDOW_S[1] + 1e-9, _SAMPLE_S)
    x0s, ctrls, meas = [], [], []
    for q, (designated, _), sag in zip(goals(), SEED_TABLE_II, sag_mm):
        x0s.append(_initial_state(m, q))
        ctrls.append(sysid.TimeSeries.from_control_names(t_ctrl, np.zeros((n, m.nu)), m))  # setpoints hold
        xyz = (np.array(designated, dtype=float) - [0.0, 0.0, sag]) / 1000.0  # only z is compared
        meas.append(sysid.TimeSeries.from_names(t_meas, np.tile(xyz, (len(t_meas), 1)), m, names=[_SENSOR]))
    names = [f"pose{i + 1}" for i in range(len(x0s))]
    absl = logging.getLogger("absl")
    level = absl.level
    absl.setLevel(logging.ERROR)  # its "sensor dimension" warning: one sensor is measured, on purpose
    try:
        return sysid.ModelSequences("table2", spec, names, x0s, ctrls, meas, allow_missing_sensors=True)
    finally:
        absl.setLevel(level)


def _z_residual(params: sysid.ParameterDict, pred: sysid.TimeSeries, meas: sysid.TimeSeries, model: mujoco.MjModel,
                return_pred_all: bool, state: np.ndarray | None = None) -> tuple:
    """measured - predicted tcp z [mm] at the measured times (x and y are not compared: the
    seed's x, y errors come from its calibration, which the plant does not model)."""
    p = pred.resample(meas.times)
    cols = p.signal_mapping[_SENSOR][1]
    z_pred, z_meas = p.data[:, cols[2]], meas.data[:, meas.signal_mapping[_SENSOR][1][2]]
    out = sysid.TimeSeries(meas.times, p.data[:, cols], meas.signal_mapping)
    return (z_meas - z_pred) * 1e3, out, meas


@dataclass(frozen=True)
class Table2Fit:
    plant: Plant
    values: dict[str, float]  # fitted value per "<joint>.<key>"
    half_widths: dict[str, float]  # its 95 % interval half-width (mujoco.sysid.calculate_intervals)
    sag_start_mm: np.ndarray  # per pose, the rollouts at the start plant
    sag_fitted_mm: np.ndarray  # per pose, the rollouts at the fitted plant
    target_sag_mm: np.ndarray  # per pose, what was fitted to


def _parameters(base: Plant, keys: dict[str, tuple[float, float]]) -> sysid.ParameterDict:
    params = sysid.ParameterDict()
    for name, (lo, hi) in keys.items():
        joint, key = name.split(".")
        params.add(sysid.Parameter(name, nominal=getattr(base.joints[joint], key), min_value=lo, max_value=hi))
    return params


class _Models:
    """Compiled models by parameter vector: the residual builds one per pose and
    finite-difference column, all poses share it."""

    def __init__(self, base: Plant) -> None:
        self.base = base
        self._cache: dict[tuple[float, ...], mujoco.MjModel] = {}

    def __call__(self, params: sysid.ParameterDict, spec: mujoco.MjSpec) -> mujoco.MjModel:
        key = tuple(np.round(params.as_vector(), 15))
        if key not in self._cache:
            if len(self._cache) > 64:
                self._cache.clear()
            self._cache[key] = _compile(_plant(params, self.base), spec)
        return self._cache[key]


def _sags(fn: Callable, params: sysid.ParameterDict, sag: np.ndarray) -> np.ndarray:
    """Per-pose sag [mm] of the rollouts: target sag + the mean z residual."""
    return sag + np.array([r.mean() for r in fn(params.as_vector(), params)[0]])


def rollout_sag_mm(plant: Plant | None = None) -> np.ndarray:
    """Per-pose sag [mm] of the fit's own rollouts (settle from rest on each goal) for a plant."""
    plant = plant if plant is not None else Plant.nominal()
    sag = seed_sag_mm()
    fn = sysid.build_residual_fn(models_sequences=[_sequences(plant, _spec(), sag)], build_model=_Models(plant),
                                 modify_residual=_z_residual, n_threads=1)
    return _sags(fn, sysid.ParameterDict(), sag)


def fit(base: Plant | None = None, *, keys: dict[str, tuple[float, float]] | None = None, max_iters: int = 30,
        n_threads: int = 2, target_sag_mm: Sequence[float] | None = None) -> Table2Fit:
    """Fit the plant keys ``keys`` (default FIT_KEYS) over ``base`` (default nominal) to the
    seed's per-pose sag, or to ``target_sag_mm`` (a check: the sag of a known plant)."""
    base = base if base is not None else Plant.nominal()
    sag = seed_sag_mm() if target_sag_mm is None else np.asarray(target_sag_mm, dtype=float)
    ms = _sequences(base, _spec(), sag)
    params = _parameters(base, keys if keys is not None else FIT_KEYS)
    fn = sysid.build_residual_fn(models_sequences=[ms], build_model=_Models(base), modify_residual=_z_residual,
                                 n_threads=n_threads)
    sag0 = _sags(fn, params, sag)
    opt, result = sysid.optimize(params, fn, optimizer="mujoco", verbose=False, max_iters=max_iters)
    _, half = sysid.calculate_intervals(fn(opt.as_vector(), opt)[0], result.jac)
    names = opt.get_non_frozen_parameter_names()
    return Table2Fit(
        plant=_plant(opt, base),
        values={n: float(opt[n].value[0]) for n in names},
        half_widths={n: float(h) for n, h in zip(names, np.atleast_1d(half))},
        sag_start_mm=sag0,
        sag_fitted_mm=_sags(fn, opt, sag),
        target_sag_mm=sag,
    )


def significant(result: Table2Fit, base: Plant | None = None) -> dict[str, tuple[float, float]]:
    """The keys of a fit (with their search ranges) whose 95 % interval excludes the start
    value: what the data supports moving. The others are better left where they were."""
    base = base if base is not None else Plant.nominal()
    out = {}
    for name, v in result.values.items():
        joint, key = name.split(".")
        if abs(v - getattr(base.joints[joint], key)) > result.half_widths[name]:
            out[name] = FIT_KEYS.get(name, (-math.inf, math.inf))
    return out
