"""Fitting the plant to bridge logs with mujoco.sysid.

Two fits, each a mujoco.sysid least-squares problem over its own observations:
- dynamics: per-joint servo stiffness and damping and the bus latency, from the joints'
  measured positions and the servos' load readings (torque: without it a joint that carries no
  gravity load shows only the ratio of damping to stiffness), rolled out in short sequences from
  the measured states with the logged commands' setpoints (delayed by the latency) as the
  servos' controls;
- horn offsets, from the camera looks of the hand (rexarm_sim.sysid.looks).
A parameter the logs cannot identify (its joint hardly moved, no looks, or a 95 % interval
wider than half its value) is reported and keeps its base value.
"""

from __future__ import annotations

import contextlib
import dataclasses
import io
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from mujoco import sysid

from ..errors import FileFormatError
from ..perception.calibration import Calibration
from ..plant import Plant
from ..robot import JOINTS, STALL_TORQUE_NM
from .log import LogData
from .looks import LookParams, hand_feature, reference_points
from .model import FORCE_SENSORS, JOINT_SENSORS, IdModel, latency_parameter, offset_parameter, scale_parameter
from .setpoints import commands_of, setpoints

__all__ = ["FitParams", "FitResult", "ParameterFit", "fit_plant"]


@dataclass(frozen=True)
class FitParams:
    """Tunables of the fit (units in the names)."""

    dynamics_joints: tuple[str, ...] = ("base", "shoulder", "elbow", "wrist1", "wrist2")
    offset_joints: tuple[str, ...] = (
        "base",
        "shoulder",
        "elbow",
    )  # what looks of a down-pointing hand resolve
    scale_bounds: tuple[float, float] = (0.3, 3.0)
    latency_max_ms: float = 40.0
    offset_max_deg: float = 5.0
    sequence_s: float = 2.0  # each rollout starts from a measured state: errors cannot build up
    min_travel_rad: float = 0.1  # a joint that moved less than this cannot show its dynamics
    min_duration_s: float = 4.0
    min_looks: int = 3
    max_ci_fraction: float = 0.5  # a scale's 95 % half-width over this fraction of it: not identified
    max_ci_offset_deg: float = 0.5  # an offset's, over this [deg]: not identified
    max_ci_latency_ms: float = 2.0  # the latency's, over this [ms]: not identified
    #: A joint whose stiffness and damping estimates correlate beyond this: only their ratio
    #: is identified (the lag behind a ramp is damping / stiffness; sag needs a gravity load).
    max_correlation: float = 0.95
    max_iters: int = 25
    #: Stop once a step changes the parameters by less than this, relative: a thousandth of a
    #: scale is far inside what the logs resolve (the targets are 10-15 %), and the last
    #: Gauss-Newton steps on quantised encoder data only polish the noise.
    xtol: float = 1e-3
    threads: int = 2
    look: LookParams = field(default_factory=LookParams)


@dataclass(frozen=True)
class ParameterFit:
    name: str  # the plant key, e.g. joints.shoulder.stiffness_scale
    base: float
    fitted: float
    half_width: float  # of the 95 % interval
    identified: bool
    why: str = ""


@dataclass
class FitResult:
    plant: Plant
    parameters: list[ParameterFit]
    rms_before_deg: dict[str, float]
    rms_after_deg: dict[str, float]
    unidentified: list[str]
    looks: int
    duration_s: float
    report: dict = field(default_factory=dict)  # what --report needs (sysid's inputs and outputs)


def _quiet(fn, *a, **k):  # noqa: ANN001, ANN002, ANN003, ANN202
    """mujoco.sysid's optimiser prints every iteration: keep the command's output readable."""
    with contextlib.redirect_stdout(io.StringIO()):
        return fn(*a, **k)


#: Each log's control times are shifted by this much per log, so a sequence's first control
#: time names its log and start (the rollout finds its commands by it).
_LOG_TIME_SHIFT_S = 1e5


def _sequences(logs: list[LogData], idm: IdModel, fp: FitParams) -> tuple[list, list, list, list, dict]:
    """Rollout sequences of ``fp.sequence_s`` from every log's torque-on stretches."""
    model = idm.spec().compile()
    dt = model.opt.timestep
    names, x0s, controls, sensors, sources = [], [], [], [], {}
    for li, log in enumerate(logs):
        cmd = commands_of(log)
        t, on = log.t_s, log.torque_on
        start = 0
        while start < len(t) - 2:
            if not on[start]:
                start += 1
                continue
            end = start
            while end + 1 < len(t) and on[end + 1] and t[end + 1] - t[start] <= fp.sequence_s + 1e-9:
                end += 1
            if t[end] - t[start] >= 0.5 * fp.sequence_s:
                t0 = t[start]
                n = int(round((t[end] - t0) / dt))
                grid = t0 + np.arange(n + 1) * dt
                shift = li * _LOG_TIME_SHIFT_S
                ctrl = sysid.TimeSeries(grid + shift, setpoints(cmd, grid))
                # MuJoCo's sensors read the state a step before their time stamp: measured
                # samples are compared one step later so the latency is not biased by it.
                rows = slice(start + 1, end + 1)
                torque = log.load[rows] * STALL_TORQUE_NM  # the load register: a fraction of stall torque
                meas = sysid.TimeSeries(t[rows] - t0 + dt, np.hstack([log.q_rad[rows], torque]))
                names.append(f"log{li}_t{t0:.2f}")
                x0s.append(idm.initial_state(model, log.q_rad[start], log.qd_rad_s[start]))
                controls.append(ctrl)
                sensors.append(meas)
                sources[round(t0 + shift, 6)] = (cmd, shift)
            start = end
    return names, x0s, controls, sensors, sources  # type: ignore[return-value]


def _delayed_rollout(commands: dict[float, tuple]):  # noqa: ANN202
    """A custom rollout: each sequence's controls are its setpoints with the latency parameter's delay."""

    def rollout(*, models, datas, control_signal, initial_states, param_dicts, **kw):  # noqa: ANN001, ANN003, ANN202
        per = len(control_signal) // len(param_dicts)
        out = []
        for i, ts in enumerate(control_signal):
            delay = float(param_dicts[i // per]["bus.latency_ms"].value[0]) * 1e-3
            cmd, shift = commands[round(float(ts.times[0]), 6)]
            out.append(sysid.TimeSeries(ts.times, setpoints(cmd, ts.times - shift, delay), ts.signal_mapping))
        return sysid.sysid_rollout(models, datas, out, initial_states, **kw)

    return rollout


def _raw_residual():  # noqa: ANN202
    """sysid's residual in SI units (no per-column normalisation: a joint held still has a zero
    column). The measured series takes the prediction's mapping object: sysid compares the two
    mappings with ``!=``, which cannot compare the index arrays of a 3-D sensor."""
    transform = sysid.SignalTransform(normalize=False)

    def modify(params, pred, meas, model, return_pred_all, state=None):  # noqa: ANN001, ANN202
        res, pred, meas = transform.apply(params, pred, meas, model, return_pred_all, state=state)
        return res, pred, dataclasses.replace(meas, signal_mapping=pred.signal_mapping)

    return modify


def _cached_build():  # noqa: ANN202
    """sysid builds the model once per sequence for every parameter vector it tries; with tens
    of sequences a compile per sequence costs more than the rollouts. Same vector, same model."""
    cache: dict[tuple, mujoco.MjModel] = {}

    def build(params: sysid.ParameterDict, spec: mujoco.MjSpec) -> mujoco.MjModel:
        key = (id(spec), tuple(np.round(params.as_vector(), 12)))
        if key not in cache:
            if len(cache) > 256:
                cache.clear()
            cache[key] = sysid.apply_param_modifiers(params, spec)
        return cache[key]

    return build


def _rms_deg(residuals: list[np.ndarray]) -> dict[str, float]:
    """RMS of the joint-position residuals [deg] (the first 7 columns; the torques follow)."""
    r = np.concatenate([np.asarray(x).reshape(-1, 2 * len(JOINTS))[:, : len(JOINTS)] for x in residuals])
    return {j: float(np.degrees(np.sqrt(np.mean(r[:, i] ** 2)))) for i, j in enumerate(JOINTS)}


def _judge(
    names: list[str], x: np.ndarray, half: np.ndarray, cov: np.ndarray, fp: FitParams, base: dict[str, float]
) -> list[ParameterFit]:
    sd = np.sqrt(np.clip(np.diag(cov), 1e-300, None))
    corr = cov / np.outer(sd, sd)
    out = []
    for i, (name, value, hw) in enumerate(zip(names, x, half)):
        if name.endswith("offset_deg"):
            limit, unit = fp.max_ci_offset_deg, f"{fp.max_ci_offset_deg:g} deg"
        elif name.startswith("bus."):
            limit, unit = fp.max_ci_latency_ms, f"{fp.max_ci_latency_ms:g} ms"
        else:
            limit, unit = fp.max_ci_fraction * abs(value), f"{fp.max_ci_fraction:.0%} of it"
        ok = bool(np.isfinite(hw)) and hw <= limit
        why = (
            ""
            if ok
            else (
                f"its 95 % interval (+-{hw:.3g}) is wider than {unit}"
                if np.isfinite(hw)
                else "the logs carry no information on it"
            )
        )
        partner = (
            name.replace("stiffness_scale", "damping_scale")
            if "stiffness" in name
            else name.replace("damping_scale", "stiffness_scale")
        )
        if ok and partner != name and partner in names:
            r = float(corr[i, names.index(partner)])
            if abs(r) > fp.max_correlation:
                ok, why = (
                    False,
                    (
                        f"only the ratio of stiffness to damping is identified (their estimates correlate "
                        f"{r:+.3f}: the joint carries too little gravity load in the holds)"
                    ),
                )
        out.append(ParameterFit(name, base[name], float(value), float(hw), ok, why))
    return out


def _fit(params: sysid.ParameterDict, residual_fn, fp: FitParams):  # noqa: ANN001, ANN202
    start = params.copy()
    start.move_off_bounds()  # a latency of 0 sits on its bound, where the optimiser can stall
    opt, result = _quiet(
        sysid.optimize, start, residual_fn, optimizer="mujoco", max_iters=fp.max_iters, xtol=fp.xtol
    )
    res = residual_fn(opt.as_vector(), opt, return_pred_all=True)[0]
    cov, half = sysid.calculate_intervals([np.ravel(r) for r in res], result.jac)
    return opt, result, half, cov


def fit_plant(
    logs: list[LogData], base: Plant, cal: Calibration | None, fp: FitParams = FitParams(), say=print
) -> FitResult:  # noqa: ANN001
    """Fit the plant to the logs, starting from ``base``; ``cal`` maps the looks to the world."""
    duration = sum(log.duration_s for log in logs)
    if duration < fp.min_duration_s:
        raise FileFormatError(
            f"{logs[0].path}: {duration:.1f} s of log is too short to identify anything "
            f"(at least {fp.min_duration_s:g} s; `rexarm sysid excite` logs ~85 s)"
        )
    limits = np.median(np.concatenate([log.torque_limit for log in logs]), axis=0)
    idm = IdModel(base, limits)
    names, x0s, controls, sensors, commands = _sequences(logs, idm, fp)
    if len(names) < 2:
        raise FileFormatError(
            f"{logs[0].path}: the logs hold {len(names)} stretch(es) of {fp.sequence_s:g} s with "
            "torque on: too few to identify anything"
        )
    travel = np.max([np.ptp(log.goal_rad, axis=0) for log in logs], axis=0)
    unidentified: list[str] = []
    params = sysid.ParameterDict()
    for j in fp.dynamics_joints:
        if travel[JOINTS.index(j)] < fp.min_travel_rad:
            unidentified += [f"joints.{j}.stiffness_scale", f"joints.{j}.damping_scale"]
            say(
                f"cannot identify joints.{j}.stiffness_scale, damping_scale: the joint moved "
                f"{math.degrees(travel[JOINTS.index(j)]):.1f} deg in the logs (at least {math.degrees(fp.min_travel_rad):.0f})"
            )
            continue
        for kind in ("stiffness_scale", "damping_scale"):
            params.add(scale_parameter(idm, j, kind, *fp.scale_bounds))
    params.add(latency_parameter(idm, fp.latency_max_ms))
    spec = idm.spec()
    ms = sysid.ModelSequences(
        "arm",
        spec,
        names,
        x0s,
        controls,
        [
            sysid.TimeSeries.from_names(s.times, s.data, spec.compile(), [*JOINT_SENSORS, *FORCE_SENSORS])
            for s in sensors
        ],
    )
    residual_fn = sysid.build_residual_fn(
        models_sequences=[ms],
        custom_rollout=_delayed_rollout(commands),
        modify_residual=_raw_residual(),
        build_model=_cached_build(),
        n_threads=fp.threads,
    )
    say(f"dynamics: {len(params)} parameters over {len(names)} sequences ({duration:.0f} s of log)")
    before = residual_fn(params.as_vector(), params)[0]
    t0 = time.perf_counter()
    opt, result, half, cov = _fit(params, residual_fn, fp)
    say(f"dynamics: {len(result.extras.get('objective', []))} iterations in {time.perf_counter() - t0:.0f} s")
    after = residual_fn(opt.as_vector(), opt)[0]
    base_values = {n: float(params[n].nominal[0]) for n in params.get_non_frozen_parameter_names()}
    fits = _judge(opt.get_non_frozen_parameter_names(), opt.as_vector(), half, cov, fp, base_values)

    looks = sum(len(log.look_t_s) for log in logs)
    look_report: dict = {}
    if looks < fp.min_looks:
        unidentified += [f"joints.{j}.offset_deg" for j in fp.offset_joints]
        say(
            f"cannot identify the horn offsets: the logs hold {looks} camera looks (at least {fp.min_looks}; "
            "run `rexarm sysid excite` with a camera)"
        )
    elif cal is None:
        raise FileFormatError("the logs have camera looks but no calibration was given for them")
    else:
        fits += _fit_offsets(logs, idm, cal, fp, say, look_report)

    values: dict = {"joints": {}}
    for f in fits:
        if not f.identified:
            unidentified.append(f.name)
            say(f"cannot identify {f.name}: {f.why}; it keeps its base value {f.base:g}")
            continue
        parts = f.name.split(".")
        if parts[0] == "joints":
            values["joints"].setdefault(parts[1], {})[parts[2]] = round(f.fitted, 6)
        else:
            values.setdefault(parts[0], {})[parts[1]] = round(f.fitted, 4)
    plant = base.with_values(values, source="fitted")
    report = {
        "ms": [ms],
        "params": params,
        "opt": opt,
        "result": result,
        "residual_fn": residual_fn,
        **look_report,
    }
    return FitResult(plant, fits, _rms_deg(before), _rms_deg(after), unidentified, looks, duration, report)


def _fit_offsets(
    logs: list[LogData], idm: IdModel, cal: Calibration, fp: FitParams, say, report: dict
) -> list[ParameterFit]:  # noqa: ANN001
    """Horn offsets from the looks: one tiny model per look, its hand point as a framepos sensor."""
    from ..perception.registration import WorldMapper

    mapper = WorldMapper(cal)
    q = np.concatenate([log.look_q_rad for log in logs])
    seen = []
    for log in logs:
        from ..camera.base import Frame

        for t, qi, rgb, depth in zip(log.look_t_s, log.look_q_rad, log.look_rgb, log.look_depth_raw):
            seen.append(hand_feature(Frame(rgb, depth, float(t)), mapper, qi, fp.look))
    local = reference_points(idm.base, cal, q, fp.look)
    params = sysid.ParameterDict()
    for j in fp.offset_joints:
        params.add(offset_parameter(idm, j, fp.offset_max_deg))
    group = []
    for i, (qi, point, c) in enumerate(zip(q, local, seen)):
        spec = idm.spec(sites={f"look{i}": ("hand", point)})
        model = spec.compile()
        dt = model.opt.timestep
        x0 = idm.initial_state(model, qi, np.zeros(len(JOINTS)))
        ctrl = sysid.TimeSeries(np.arange(4) * dt, np.tile(qi, (4, 1)))
        meas = sysid.TimeSeries.from_names(np.array([2 * dt]), c[None, :], model, [f"look{i}"])
        group.append(sysid.ModelSequences(f"look{i}", spec, f"look{i}", x0, ctrl, meas))
    residual_fn = sysid.build_residual_fn(
        models_sequences=group, modify_residual=_raw_residual(), n_threads=1
    )
    say(f"horn offsets: {len(params)} parameters from {len(seen)} camera looks")
    before = np.concatenate([np.ravel(r) for r in residual_fn(params.as_vector(), params)[0]])
    opt, result, half, cov = _fit(params, residual_fn, fp)
    after = np.concatenate([np.ravel(r) for r in residual_fn(opt.as_vector(), opt)[0]])
    report.update(
        look_rms_before_mm=float(np.sqrt(np.mean(before**2)) * 1e3),
        look_rms_after_mm=float(np.sqrt(np.mean(after**2)) * 1e3),
    )
    base_values = {n: float(params[n].nominal[0]) for n in params.get_non_frozen_parameter_names()}
    return _judge(opt.get_non_frozen_parameter_names(), opt.as_vector(), half, cov, fp, base_values)


def save_report(result: FitResult, directory: str | Path) -> list[Path]:
    """sysid's HTML report and result files, and a plot of the fit, into ``directory``."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    r = result.report
    _quiet(sysid.save_results, out, r["ms"], r["params"], r["opt"], r["result"], r["residual_fn"])
    _quiet(
        sysid.default_report,
        r["ms"],
        r["params"],
        r["opt"],
        r["residual_fn"],
        r["result"],
        title="rexarm plant identification",
        save_path=out,
        generate_videos=False,
    )
    return sorted(out.iterdir())
