"""The virtual servo bus: ids 1-7 of the rexarm, answering over a pseudo-terminal, moving the twin.

Any Dynamixel client (dynamixel-sdk, the bridge, the course's own code) opens the pty path and
sees the real servos' model numbers, control tables and protocol behaviour: PING, READ, WRITE,
REG_WRITE/ACTION, SYNC_WRITE, SYNC_READ (2.0), BULK_READ (MX on 1.0; 2.0), REBOOT (2.0), status
return level, return delay time, error bits, checksum / CRC and byte stuffing.

Simulated time. The bus never lets the twin run on its own wall clock in the default
`lockstep` mode: the twin advances only when a client writes the *clock device*, an extra
Protocol 2.0 device at id CLOCK_ID (not a servo: model number CLOCK_MODEL, registers
`sim_time_us` and `target_time_us`). Writing target_time_us steps the physics up to that time
and acknowledges once it is there; the target is absolute, so a retried write is harmless. The
bridge finds the clock device at connect and then reads its time from it and waits by writing
it, so a run through the bus is as deterministic as a run on `--backend sim`, whatever the
machine's speed. On a real bus nobody answers at CLOCK_ID and the bridge uses wall-clock time.
In `realtime` mode (for clients that know nothing of the clock device) a thread advances the
twin with wall-clock time instead and the clock device is absent. In `auto` mode (what
`rexarm bus serve` does for strangers) the twin runs on the wall clock, as a real bus would,
until a client first writes the clock device; from then on it is lockstep.

Between two clock writes the twin stands still, so a camera sharing the same Twin object can
render from another thread then (hold `bus.lock` to be sure).
"""

from __future__ import annotations

import os
import random
import select
import sys
import termios
import threading
import time
import tty
from collections.abc import Callable

from ..twin import Twin
from .clock_device import CLOCK_ID, CLOCK_MODEL, CLOCK_REGS, ClockDevice
from .faults import FaultSpec, temperature_step
from .profile import DEFAULT_PROFILE, HardwareProfile, load_profile
from .instructions import InstructionSet
from .protocol import PacketParser
from .servo import VirtualServo
from .twin_servos import TwinServos

__all__ = ["VirtualBus", "CLOCK_ID", "CLOCK_MODEL", "CLOCK_REGS", "CLOCK_MODES"]

#: How the twin's time advances: see the module docstring.
CLOCK_MODES = ("lockstep", "realtime", "auto")

#: Physics chunk between fault-model updates [s].
_CHUNK_S = 0.005
#: Bit time on the wire: 1 start + 8 data + 1 stop bits per byte.
_BITS_PER_BYTE = 10
#: An incomplete packet is dropped after this long without new bytes (servo receive timeout).
_RX_TIMEOUT_S = 0.02


class VirtualBus(InstructionSet):
    """Servos of a hardware profile, backed by a Twin, served on a pty (or fed bytes directly)."""

    def __init__(
        self,
        twin: Twin | None = None,
        profile: HardwareProfile | None = None,
        *,
        faults: FaultSpec = FaultSpec(),
        wire_timing: bool = False,
        realtime: bool = False,
        clock_mode: str | None = None,
        baud: int = 1_000_000,
    ) -> None:
        """clock_mode: one of CLOCK_MODES (default "realtime" if realtime else "lockstep")."""
        mode = clock_mode if clock_mode is not None else ("realtime" if realtime else "lockstep")
        if mode not in CLOCK_MODES:
            raise ValueError(f"unknown clock mode {mode!r} (accepted: {', '.join(CLOCK_MODES)})")
        self.twin = twin if twin is not None else Twin()
        self.profile = profile if profile is not None else load_profile(DEFAULT_PROFILE)
        self.motors = TwinServos(self.twin)
        self.servos: dict[int, VirtualServo] = {j.id: VirtualServo(j, self.motors) for j in self.profile.joints}
        self.clock = None if mode == "realtime" else ClockDevice(self)
        self.clock_mode = mode
        self.faults = faults
        self.wire_timing = wire_timing
        self.realtime = mode != "lockstep"  # the twin follows the wall clock (until a clock write, in auto)
        self.on_lockstep: Callable[[float], None] | None = None  # auto mode: told the sim time of the switch
        self.baud = baud
        self.lock = threading.RLock()
        self.target_s = self.twin.time_s
        self.torque_log: list[tuple[float, int, bool]] = []  # (sim time, id, torque on) changes
        self.stats = {"packets": 0, "replies": 0, "dropped": 0, "corrupted": 0, "bad_checksum": 0, "wrong_baud": 0}
        self._rng = random.Random(faults.seed)
        self._parser = PacketParser()
        self._pending_inject = sorted(faults.inject, key=lambda x: x[1])
        self._saturated_s = {i: 0.0 for i in self.servos}
        self._last_torque = {i: False for i in self.servos}
        self._master: int | None = None
        self._slave: int | None = None
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._wire_free_at = 0.0
        self.on_reply: Callable[[bytes], None] | None = None  # tests: see every reply

    # --- the pty --------------------------------------------------------------------------
    def open_pty(self) -> str:
        """Create the pseudo-terminal; returns the path a client opens."""
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        attrs = termios.tcgetattr(self._slave)
        attrs[4] = attrs[5] = getattr(termios, "B1000000", attrs[4])
        termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
        return os.ttyname(self._slave)

    def start(self) -> str:
        """Open the pty and serve it from a daemon thread; returns its path.

        In-process, the bus competes for the GIL with the client's receive loop, which
        dynamixel-sdk busy-waits; each syscall the bus makes would then wait out a whole GIL
        switch interval (5 ms by default) and replies would miss the SDK's timeout. The
        interval is therefore lowered to 0.5 ms for the process.
        """
        sys.setswitchinterval(min(sys.getswitchinterval(), 0.0005))
        path = self.open_pty()
        self._thread = threading.Thread(target=self.serve_forever, name="virtual-bus", daemon=True)
        self._thread.start()
        return path

    def request_stop(self) -> None:
        """Make serve_forever() return (safe from a signal handler)."""
        self._stop.set()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self._master = self._slave = None

    def __enter__(self) -> VirtualBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def serve_forever(self) -> None:
        assert self._master is not None, "open_pty() first"
        wall0, sim0 = time.perf_counter(), self.twin.time_s
        last_rx = time.perf_counter()
        while not self._stop.is_set():
            idle = 0.002 if self.realtime or self._parser.pending() else 0.05
            r, _, _ = select.select([self._master], [], [], idle)
            now = time.perf_counter()
            if self.realtime:
                with self.lock:
                    self.advance_to(sim0 + (now - wall0))
            if not r:
                if self._parser.pending() and now - last_rx > _RX_TIMEOUT_S:
                    self._parser.drop_partial()
                    self._handle_bytes(b"", now)
                continue
            try:
                data = os.read(self._master, 4096)
            except OSError:
                break
            last_rx = now
            if not self._baud_ok():
                self.stats["wrong_baud"] += 1
                continue
            self._handle_bytes(data, now)

    def _baud_ok(self) -> bool:
        want = getattr(termios, f"B{self.baud}", None)
        if want is None or self._slave is None:
            return True
        return termios.tcgetattr(self._slave)[5] == want

    def _handle_bytes(self, data: bytes, t_rx: float) -> None:
        for pkt in self._parser.feed(data):
            with self.lock:
                replies = self.handle(pkt)
            self._send(replies, pkt.size, t_rx)

    # --- wire ---------------------------------------------------------------------------
    def _send(self, replies: list[tuple[int, bytes, float]], rx_bytes: int, t_rx: float) -> None:
        byte_s = _BITS_PER_BYTE / self.baud
        t = max(t_rx, self._wire_free_at) + rx_bytes * byte_s
        for dxl_id, pkt, delay in replies:
            t += delay + len(pkt) * byte_s
            if dxl_id in self.servos and self.faults.any:
                u = self._rng.random()
                if u < self.faults.drop:
                    self.stats["dropped"] += 1
                    continue
                if u < self.faults.drop + self.faults.corrupt:
                    b = bytearray(pkt)
                    b[self._rng.randrange(len(b))] ^= self._rng.randrange(1, 256)
                    pkt = bytes(b)
                    self.stats["corrupted"] += 1
                if self.faults.latency_s:
                    t += self.faults.latency_s
            if self.wire_timing or self.faults.latency_s:
                _sleep_until(t)
            self.stats["replies"] += 1
            if self.on_reply is not None:
                self.on_reply(pkt)
            if self._master is not None:
                os.write(self._master, pkt)
        self._wire_free_at = t

    # --- simulated time -------------------------------------------------------------------
    def clock_written(self) -> None:
        """A client wrote the clock device: in auto mode, leave the wall clock for lockstep."""
        if self.clock_mode == "auto" and self.realtime:
            self.realtime = False
            if self.on_lockstep is not None:
                self.on_lockstep(self.twin.time_s)

    def advance_to(self, t_s: float) -> None:
        """Step the twin until its clock reads t_s, updating the fault models every chunk."""
        with self.lock:
            self.target_s = max(self.target_s, t_s)
            dt = self.twin.timestep_s
            while self.twin.time_s < t_s - dt / 2:
                n = max(1, min(round(_CHUNK_S / dt), round((t_s - self.twin.time_s) / dt)))
                self.motors.step(n)
                self._update_faults(n * dt)

    def _update_faults(self, dt: float) -> None:
        f = self.faults
        t = self.twin.time_s
        while self._pending_inject and self._pending_inject[0][1] <= t:
            dxl_id, _, name = self._pending_inject.pop(0)
            if dxl_id in self.servos:
                self.servos[dxl_id].latch(name)
        if f.overload:
            sat = self.motors.at_torque_limit()
            for dxl_id, s in self.servos.items():
                self._saturated_s[dxl_id] = self._saturated_s[dxl_id] + dt if sat[s.index] else 0.0
                if self._saturated_s[dxl_id] >= f.overload_hold_s:
                    s.latch("overload")
        if f.thermal:
            loads = self.motors.loads()
            for s in self.servos.values():
                s.temperature_c = temperature_step(s.temperature_c, abs(loads[s.index]), dt, f.heat)
                if s.temperature_c > s.get("temperature_limit"):
                    s.latch("overheating")
        self._log_torque()

    def _log_torque(self) -> None:
        for dxl_id, s in self.servos.items():
            on = bool(self.motors.enabled[s.index])
            if on != self._last_torque[dxl_id]:
                self._last_torque[dxl_id] = on
                self.torque_log.append((self.twin.time_s, dxl_id, on))

def _sleep_until(t: float) -> None:
    """Wait until perf_counter() reaches t: sleep the coarse part, spin the last 200 us."""
    while True:
        left = t - time.perf_counter()
        if left <= 0:
            return
        if left > 3e-4:
            time.sleep(left - 2e-4)
