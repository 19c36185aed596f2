"""The hw backend: the real rexarm (or the virtual bus) through the Dynamixel bridge.

Same Arm interface as the sim backend; limits are enforced above in Arm. Every wait is a loop
of control cycles (profile.cycle_s): advance the clock one cycle, read position, speed and load
of every servo (voltage and temperature every telemetry_every cycles), stop on a named fault,
check the E-stop. Moving speeds are sent together with the next goal (one sync write per
protocol carries goal + speed); speeds set without a goal go out at the next cycle.

Torque is released on a fault, on E-stop, on close (context manager, Ctrl-C in the CLI) and at
interpreter exit; once faulted or E-stopped the arm refuses further commands.
"""

from __future__ import annotations

import atexit
import threading
import time
import weakref
from pathlib import Path

import numpy as np

from ..dynamixel.bridge import Bridge, State
from ..dynamixel.connect import JointStatus
from ..dynamixel.faults import parse_faults
from ..dynamixel.profile import DEFAULT_PROFILE, HardwareProfile, load_profile
from ..dynamixel.transport import PortLost
from ..dynamixel.virtual_bus import VirtualBus
from ..errors import BackendError, HardwareError
from ..robot import JOINTS
from ..twin import Twin
from .base import Arm, Feedback, MAX_SPEED_RAD_S, register_backend
from .sim import DEFAULT_SPEED_FRACTION, DEFAULT_TORQUE_LIMIT

__all__ = ["DynamixelArm", "VIRTUAL"]

#: The port name that serves a virtual bus from this process (`--backend hw --port virtual`).
VIRTUAL = "virtual"


@register_backend("hw", on_twin={"port": VIRTUAL})
class DynamixelArm(Arm):
    """Six joints + gripper on a Dynamixel bus (real, or `rexarm bus serve`)."""

    backend = "hw"

    def __init__(
        self,
        port: str | None = None,
        *,
        profile: HardwareProfile | str | Path | None = None,
        torque_enabled: bool = True,
        twin: Twin | None = None,
        faults: str = "",
    ) -> None:
        """port: a serial port, a `rexarm bus serve` pty, or VIRTUAL ("virtual"): serve a
        virtual bus from a thread of this process on `twin` (a new Twin if None) with the given
        fault spec, so that a camera on the same Twin sees the world the bridge moves."""
        prof = profile if isinstance(profile, HardwareProfile) else load_profile(profile or DEFAULT_PROFILE)
        if list(prof.names) != list(JOINTS):
            raise BackendError(f"{prof.path}: joints {list(prof.names)}, the arm needs {list(JOINTS)}")
        self.profile = prof
        self.bus: VirtualBus | None = None
        if port == VIRTUAL:
            self.bus = VirtualBus(twin if twin is not None else Twin(), prof, faults=parse_faults(faults))
            port = self.bus.start()
        elif twin is not None or faults:
            raise BackendError(f"twin= and faults= need port={VIRTUAL!r} (an in-process virtual bus), got port {port!r}")
        self.bridge = Bridge(prof, port or prof.port)
        try:
            self.connect_report: list[JointStatus] = self.bridge.open()
        except BaseException:
            self._stop_bus()
            raise
        self.clock = self.bridge.clock
        n = len(JOINTS)
        self._closed = False
        self._fault: str | None = None
        self._estop = threading.Event()
        self.estop_log: list[tuple[float, float]] = []  # (requested, torque released) [s, backend clock]
        self._estop_t: float | None = None
        self.estop_wall_s: tuple[float, float] | None = None  # perf_counter at request, at release
        self._estop_wall0 = 0.0
        self.estop_sent_wall_s: float | None = None  # perf_counter when the E-stop's torque-off was sent
        self._cycles = 0
        self._good_cycle: tuple[int, float] | None = None  # (cycle, backend time) of the latest full read
        self._speed = DEFAULT_SPEED_FRACTION * MAX_SPEED_RAD_S
        self._speed_dirty: set[int] = set()
        self._goal = np.zeros(n)
        self._limit = np.full(n, DEFAULT_TORQUE_LIMIT)
        self._torque_on = False
        self._command_t = np.zeros(n)  # backend clock at each servo's last goal or speed write [s]
        #: A BridgeLog (rexarm_sim.sysid.log) that gets every control cycle, or None.
        self.log = None
        self.last_state: State | None = None
        self.temperatures_c = np.full(n, np.nan)
        self.voltages_v = np.full(n, np.nan)
        try:
            self.set_torque_limits(np.full(n, DEFAULT_TORQUE_LIMIT))
            self.set_speeds(self._speed)
            self._poll(telemetry=True)
            if torque_enabled:
                self.enable_torque()
        except BaseException:
            self.bridge.release_torque()
            self.bridge.close()
            self._stop_bus()
            raise
        _live.add(self)

    def describe(self) -> str:
        models: dict[str, int] = {}
        for j in self.profile.joints:
            models[j.model] = models.get(j.model, 0) + 1
        servos = ", ".join(f"{k} x{v}" for k, v in models.items())
        ids = ",".join(str(j.id) for j in self.profile.joints)
        where = f"{self.bridge.port_name}, a virtual bus in this process" if self.bus else self.bridge.port_name
        return (
            f"hw (dynamixel-sdk on {where} at {self.profile.baud} baud; ids {ids} answered: "
            f"{servos}; {self.clock.kind}; cycle {self.profile.cycle_s * 1e3:g} ms)"
        )

    # --- hooks ----------------------------------------------------------------------------
    def _write_goals(self, idx: np.ndarray, q_rad: np.ndarray) -> None:
        self._guard()
        self._goal[idx] = q_rad
        self._run(lambda: self.bridge.write_goals(list(idx), list(q_rad), list(self._speed[idx])))
        self._command_t[idx] = self.now()
        self._speed_dirty -= set(int(i) for i in idx)

    def _write_speeds(self, idx: np.ndarray, speed_rad_s: np.ndarray) -> None:
        self._guard()
        self._speed[idx] = speed_rad_s
        self._speed_dirty |= set(int(i) for i in idx)

    def _write_torque_limits(self, idx: np.ndarray, fraction: np.ndarray) -> None:
        self._guard()
        self._run(lambda: self.bridge.write_torque_limits(list(idx), list(fraction)))
        self._limit[idx] = fraction

    def _write_torque_enable(self, enabled: bool) -> None:
        if not enabled:
            self._torque_on = False
            if not self._closed:
                self.bridge.release_torque()
            return
        self._guard()

        def enable() -> None:
            # Hold where the arm is: goal := present before the servos get torque.
            q = self.bridge.read_state().positions_rad
            self._goal[:] = q
            self.bridge.write_goals(list(range(len(JOINTS))), list(q), list(self._speed))
            self._speed_dirty.clear()
            self.bridge.set_torque(range(len(JOINTS)), True)
            self._torque_on = True
            self._command_t[:] = self.now()

        self._run(enable)

    def feedback(self) -> Feedback:
        self._guard()
        st = self._poll()
        return Feedback(self.now(), st.positions_rad.copy(), st.speeds_rad_s.copy(), st.loads.copy())

    def now(self) -> float:
        return self.clock.now()

    def _wait(self, duration_s: float) -> None:
        end = self.now() + duration_s
        while True:
            self._guard()
            left = end - self.now()
            if left <= 1e-9:
                return
            self._run(lambda: self.clock.advance(min(self.profile.cycle_s, left), self._estop))
            self._poll()

    def goals(self) -> np.ndarray:
        """The goal positions last sent [rad]."""
        return self._goal.copy()

    def attach_log(self, log) -> None:  # noqa: ANN001 (a rexarm_sim.sysid.log.BridgeLog)
        """Log every control cycle from now on, starting with one read of where the arm is."""
        self.log = log
        log.start(self._goal)
        self._poll()

    # --- safety ---------------------------------------------------------------------------
    def estop(self) -> None:
        """E-stop, from any thread: the control cycle in flight is interrupted and the torque-off
        goes out from this thread at once (one packet exchange at most in between); the control
        loop then stops at its next step, with torque release confirmed by every servo."""
        first = self._estop_t is None
        if first:
            self._estop_t = self.now()
            self._estop_wall0 = time.perf_counter()
        self._estop.set()
        if first and not self._closed:
            self.bridge.emergency_off()
            self.estop_sent_wall_s = time.perf_counter()

    def close(self) -> None:
        if self._closed:
            return
        try:
            self.bridge.release_torque()
        finally:
            self._closed = True
            self.bridge.close()
            self._stop_bus()
            _live.discard(self)

    def _stop_bus(self) -> None:
        if self.bus is not None:
            self.bus.stop()

    # --- internals ------------------------------------------------------------------------
    def _guard(self) -> None:
        if self._closed:
            raise HardwareError("the arm is closed (torque released)")
        if self._estop.is_set():
            if not self.estop_log or self.estop_log[-1][0] != self._estop_t:
                self.bridge.release_torque()
                self.estop_wall_s = (self._estop_wall0, time.perf_counter())
                self.estop_log.append((float(self._estop_t or self.now()), self.now()))
                self._fault = "E-stop: torque released"
            raise HardwareError("E-stop: torque released")
        if self._fault is not None:
            raise HardwareError(self._fault)

    def _run(self, fn):  # noqa: ANN001, ANN202
        """Run a bus operation; on any bus error release torque and stop the arm."""
        try:
            return fn()
        except PortLost as e:
            self.bridge.release_torque()  # one unconfirmed try: nothing may be listening
            good = (f"last good cycle {self._good_cycle[0]} at {self._good_cycle[1]:.2f} s"
                    if self._good_cycle else "no good cycle yet")
            self._fault = f"{e}; {good}; torque off tried, unconfirmed"
            raise PortLost(self._fault) from e
        except HardwareError as e:
            if self._estop.is_set():
                self._guard()  # the E-stop cut this operation short: its release and log, then raise
            self._fault = str(e)
            self.bridge.release_torque()
            raise

    def _poll(self, telemetry: bool | None = None) -> State:
        if self._speed_dirty:
            idx = sorted(self._speed_dirty)
            self._run(lambda: self.bridge.write_speeds(idx, list(self._speed[idx])))
            self._speed_dirty.clear()
            self._command_t[idx] = self.now()
        self._cycles += 1
        if telemetry is None:
            telemetry = self._cycles % self.profile.telemetry_every == 0
        st = self._run(lambda: self.bridge.read_state(telemetry))
        self.last_state = st
        self._good_cycle = (self._cycles, self.now())
        if telemetry:
            self.temperatures_c, self.voltages_v = st.temperatures_c, st.voltages_v
        if self.log is not None:
            self.log.cycle(t_s=self.now(), command_t_s=self._command_t, goal_rad=self._goal, speed_rad_s=self._speed, torque_limit=self._limit,
                           torque_on=self._torque_on and not self._estop.is_set(), q_rad=st.positions_rad,
                           qd_rad_s=st.speeds_rad_s, load=st.loads, voltage_v=st.voltages_v)
        if st.faults:
            fatal = {k: v for k, v in st.faults.items() if set(v) & {"overload", "overheating", "input voltage"}}
            if fatal:
                self._fault = self.bridge.describe_faults(fatal)
                self.bridge.release_torque()
                raise HardwareError(self._fault)
        return st


_live: weakref.WeakSet[DynamixelArm] = weakref.WeakSet()


@atexit.register
def _release_all() -> None:  # interpreter exit with an arm still open: release its torque
    for arm in list(_live):
        try:
            arm.close()
        except Exception:  # noqa: BLE001 (best effort at exit)
            pass
