"""Shadow mode: an arm and a twin of it driven by the same commands, in lockstep, compared.

``ShadowedArm`` is an Arm that forwards every command (goal, speed, torque limit, torque
enable) to the arm and to a SimArm on a twin built from a model plant (what the code
predicts with), both from the arm's measured start. Every control cycle it advances the arm,
brings the shadow to the same elapsed time, and records the divergence: per joint, the arm's
measured position minus the shadow's; and the tcp. With ``alarm_deg`` it stops the arm (torque
off) as soon as an arm joint diverges further than that: a collision or a stalled servo.

The tcp divergence compares the arm's tcp with the shadow twin's. Where the arm's tcp is
known (a twin behind it: the sim backend, or the virtual bus) that twin's ground truth is
used; on a real bus only the joints are measured, so both sides go through the model's
forward kinematics (the joint divergence seen in Cartesian space).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..arm.base import MAX_SPEED_RAD_S, Arm, Feedback
from ..arm.sim import DEFAULT_SPEED_FRACTION, DEFAULT_TORQUE_LIMIT, SimArm
from ..errors import HardwareError
from ..plant import Plant
from ..robot import ARM_JOINTS, JOINTS
from ..twin import Twin

__all__ = ["DEFAULT_CYCLE_S", "TCP_FK", "TCP_TRUTH", "Divergence", "ShadowAlarm", "ShadowedArm"]

#: The tcp comparison used: both twins' ground truth, or the model's FK of both joint readings.
TCP_TRUTH = "ground truth of the arm's twin vs the shadow twin"
TCP_FK = "the model's forward kinematics of the measured joints vs of the shadow's"
#: Comparison period for an arm without a hardware profile (the profile's default cycle) [s].
DEFAULT_CYCLE_S = 0.02
#: How the shadow's links are drawn in a recording: a translucent ghost over the arm.
SHADOW_RGBA = (80, 190, 255, 90)
_N_ARM = len(ARM_JOINTS)


class ShadowAlarm(HardwareError):
    """An arm joint diverged from its shadow past the alarm threshold; torque is off."""

    def __init__(self, joint: str, divergence_deg: float, limit_deg: float, t_s: float) -> None:
        self.joint, self.divergence_deg, self.limit_deg, self.t_s = joint, divergence_deg, limit_deg, t_s
        super().__init__(
            f"shadow alarm: {joint} diverged {divergence_deg:.2f} deg from its twin (limit {limit_deg:g} deg) "
            f"at t = {t_s:.2f} s; torque off"
        )


@dataclass
class Divergence:
    """Arm vs shadow at every control cycle: joints [rad] (JOINTS order) and tcp [m]."""

    t_s: list[float] = field(default_factory=list)
    arm_rad: list[np.ndarray] = field(default_factory=list)
    shadow_rad: list[np.ndarray] = field(default_factory=list)
    arm_tcp_m: list[np.ndarray] = field(default_factory=list)
    shadow_tcp_m: list[np.ndarray] = field(default_factory=list)

    def joints_rad(self) -> np.ndarray:
        """arm - shadow per cycle, (cycles, 7) [rad]."""
        if not self.t_s:
            return np.zeros((0, len(JOINTS)))
        return np.array(self.arm_rad) - np.array(self.shadow_rad)

    def tcp_m(self) -> np.ndarray:
        """|arm tcp - shadow tcp| per cycle [m]."""
        if not self.t_s:
            return np.zeros(0)
        return np.linalg.norm(np.array(self.arm_tcp_m) - np.array(self.shadow_tcp_m), axis=1)

    def as_dict(self) -> dict:
        e, d = np.degrees(self.joints_rad()), self.tcp_m() * 1e3
        rms = np.sqrt((e**2).mean(axis=0)) if len(e) else np.zeros(len(JOINTS))
        mx = np.abs(e).max(axis=0) if len(e) else np.zeros(len(JOINTS))
        return {
            "joints": {j: {"rms_deg": float(a), "max_deg": float(b)} for j, a, b in zip(JOINTS, rms, mx)},
            "tcp_rms_mm": float(np.sqrt((d**2).mean())) if len(d) else 0.0,
            "tcp_max_mm": float(d.max()) if len(d) else 0.0,
            "cycles": len(self.t_s),
        }


class ShadowedArm(Arm):
    """``arm`` with a twin of it (a SimArm on Twin(plant=model)) driven alongside.

    Reads (feedback, clock) are the arm's: a controller on this Arm drives the arm, the shadow
    only follows. ``divergence`` grows by one sample per control cycle. ``recorder`` (a
    record.Recorder) gets the shadow's joints and links each cycle.
    """

    backend = "shadow"

    def __init__(
        self,
        arm: Arm,
        model: Plant | None = None,
        *,
        alarm_deg: float | None = None,
        cycle_s: float | None = None,
        recorder: object | None = None,
        torque_enabled: bool = True,
    ) -> None:
        self.arm = arm
        self.model = model if model is not None else Plant.nominal()
        self.alarm_deg = alarm_deg
        self.recorder = recorder
        profile = getattr(arm, "profile", None)
        self.cycle_s = cycle_s or getattr(profile, "cycle_s", DEFAULT_CYCLE_S)
        start = arm.feedback().positions_rad
        twin = Twin(plant=self.model)
        twin.set_joint_positions(start)  # the shadow starts where the arm was measured
        self.shadow = SimArm(twin, torque_enabled=False)
        self.divergence = Divergence()
        self._arm_t0, self._shadow_t0 = arm.now(), self.shadow.now()
        self.arm_twin = self._find_arm_twin()  # the arm's ground truth, where there is one
        self.tcp_source = TCP_TRUTH if self.arm_twin is not None else TCP_FK
        self._fk_data = mujoco.MjData(twin.model)
        self._logged_arm_s = -math.inf
        # The same register state on both sides before the first command.
        self.set_torque_limits(np.full(len(JOINTS), DEFAULT_TORQUE_LIMIT))
        self.set_speeds(DEFAULT_SPEED_FRACTION * MAX_SPEED_RAD_S)
        if torque_enabled:
            self.enable_torque()

    def describe(self) -> str:
        return f"{self.arm.describe()}; shadow: {self.shadow.describe()}, model {self.model.source}"

    # --- commands go to both -------------------------------------------------------------
    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None:
        self._catch_up()
        for a in (self.arm, self.shadow):
            if list(idx) == [6]:
                a.set_gripper(float(q_rad[0]))
            else:
                a.set_positions(q_rad)

    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None:
        self._catch_up()
        self.arm.set_speeds(speed_rad_s)
        self.shadow.set_speeds(speed_rad_s)

    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None:
        self._catch_up()
        self.arm.set_torque_limits(fraction)
        self.shadow.set_torque_limits(fraction)

    def _write_torque_enable(self, enabled: bool) -> None:
        if enabled:
            self._catch_up()
            self.arm.enable_torque()
            self.shadow.enable_torque()
        else:  # the arm first, whatever the shadow does
            self.arm.disable_torque()
            self.shadow.disable_torque()

    # --- reads and the clock are the arm's ------------------------------------------------
    def feedback(self) -> Feedback:
        return self.arm.feedback()

    def now(self) -> float:
        return self.arm.now()

    def _wait(self, duration_s: float) -> None:
        """Run both for duration_s of the arm's clock, comparing them every control cycle."""
        end = self.arm.now() + duration_s
        while (left := end - self.arm.now()) > 1e-9:
            self.arm.wait(min(self.cycle_s, left))
            self._catch_up()
            self._compare()

    def goals(self) -> np.ndarray:
        return self.arm.goals() if hasattr(self.arm, "goals") else self.shadow.goals()

    def estop(self) -> None:
        stop = getattr(self.arm, "estop", None)
        if callable(stop):
            stop()

    def close(self) -> None:
        try:
            self.arm.close()
        finally:
            self.shadow.close()

    @property
    def bridge(self) -> object | None:
        """The arm's Dynamixel bridge (None off the hw backend): the recorder's fault log."""
        return getattr(self.arm, "bridge", None)

    @property
    def last_state(self) -> object | None:
        return getattr(self.arm, "last_state", None)

    # --- internals ------------------------------------------------------------------------
    def _find_arm_twin(self) -> Twin | None:
        """The twin standing in for the arm, if any (sim backend, or a virtual bus)."""
        twin = getattr(self.arm, "twin", None)
        if twin is None:
            twin = getattr(getattr(self.arm, "bus", None), "twin", None)
        return twin

    def _catch_up(self) -> None:
        """Advance the shadow to the arm's elapsed time (whole physics steps)."""
        lag = (self.arm.now() - self._arm_t0) - (self.shadow.now() - self._shadow_t0)
        n = round(lag / self.shadow.twin.timestep_s)
        if n > 0:
            self.shadow.wait(n * self.shadow.twin.timestep_s)

    def _model_tcp(self, q_rad: np.ndarray) -> np.ndarray:
        """tcp position [m] of the model (the shadow twin's kinematics) at joint readings q."""
        m, d, tw = self.shadow.twin.model, self._fk_data, self.shadow.twin
        d.qpos[:] = m.qpos0
        d.qpos[tw.qpos_adr] = q_rad
        mujoco.mj_kinematics(m, d)
        return d.site_xpos[tw.tcp_site].copy()

    def _measured(self) -> np.ndarray:
        """The arm's joints [rad] as last read: the hw backend reads every servo at the end of
        each cycle of its wait (``last_state``), so a second bus read is not needed."""
        state = getattr(self.arm, "last_state", None)
        return state.positions_rad.copy() if state is not None else self.arm.feedback().positions_rad

    def _compare(self) -> None:
        q_arm = self._measured()
        q_sh = self.shadow.feedback().positions_rad
        if self.arm_twin is not None:
            tcp_arm, tcp_sh = self.arm_twin.tcp_pose()[:3, 3], self.shadow.twin.tcp_pose()[:3, 3]
        else:
            tcp_arm, tcp_sh = self._model_tcp(q_arm), self._model_tcp(q_sh)
        t = self.arm.now()
        dv = self.divergence
        dv.t_s.append(t)
        dv.arm_rad.append(q_arm)
        dv.shadow_rad.append(q_sh)
        dv.arm_tcp_m.append(tcp_arm)
        dv.shadow_tcp_m.append(tcp_sh)
        self._log(t, q_sh, q_arm - q_sh, float(np.linalg.norm(tcp_arm - tcp_sh)))
        if self.alarm_deg is not None:
            e = np.degrees(np.abs(q_arm[:_N_ARM] - q_sh[:_N_ARM]))
            worst = int(np.argmax(e))
            if e[worst] > self.alarm_deg:
                self.arm.disable_torque()
                self.shadow.disable_torque()
                alarm = ShadowAlarm(ARM_JOINTS[worst], float(e[worst]), self.alarm_deg, t)
                log_fault = getattr(self.recorder, "log_fault", None)
                if log_fault is not None:
                    log_fault(str(alarm))
                raise alarm

    def _log(self, t: float, q_shadow: np.ndarray, joints_rad: np.ndarray, tcp_m: float) -> None:
        rec = self.recorder
        if rec is None or not getattr(rec, "enabled", False):
            return
        rec.set_time(t)
        rec.log_shadow(q_shadow, joints_rad, tcp_m)
        if t - self._logged_arm_s >= 0.1:
            rec.log_arm(self.shadow.twin, root="world/shadow", rgba=SHADOW_RGBA)
            self._logged_arm_s = t

