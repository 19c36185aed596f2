"""Figures of the Dynamixel bridge over the virtual bus (printed, not asserted).

1. Full bridge cycle (goal + moving speed of 7 servos written by sync write per protocol;
   position, speed and load of 7 read back: bulk read MX, plain reads AX, sync read XL) over
   `rexarm bus serve --wire-timing` in a separate process, against the lower bound of the same
   packet bytes at 1 Mbps (10 bits per byte, return delay 0), as a ratio.
2. Pick and carry a cube through the bridge with 2 % dropped and 0.5 % corrupted status
   packets, on N fault seeds.
3. E-stop: time from the request to torque off on every servo, in control cycles.
4. `execute` tracking of the course waypoints through the bridge vs the sim backend.

    .venv/bin/python bench/bench_bus.py [--cycles 2000] [--seeds 10] [--only cycle,faults,estop,tracking] [--breakdown]
"""

from __future__ import annotations

import argparse
import cProfile
import dataclasses
import os
import pstats
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import numpy as np

from rexarm_sim.arm.dynamixel import DynamixelArm
from rexarm_sim.arm.sim import SimArm
from rexarm_sim.control import execute_waypoints
from rexarm_sim.dynamixel.bridge import Bridge
from rexarm_sim.dynamixel.checks import (
    PLACE_XY_M,
    fast_profile,
    pick_and_carry,
    virtual_arm,
    wire_bytes,
)
from rexarm_sim.dynamixel.connect import connect
from rexarm_sim.dynamixel.transport import Port
from rexarm_sim.dynamixel.virtual_bus import VirtualBus
from rexarm_sim.errors import HardwareError
from rexarm_sim.robot import ARM_JOINTS
from rexarm_sim.twin import Block
from rexarm_sim.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[1]


def _cycles(bridge: Bridge, n: int) -> float:
    """n full cycles (goals + speeds of every servo written, their state read); seconds each."""
    idx = list(range(len(bridge.joints)))
    q, v = np.zeros(len(idx)), np.full(len(idx), 1.0)
    t0 = time.perf_counter()
    for k in range(n):
        bridge.write_goals(idx, q + 0.001 * (k % 2), v)
        bridge.read_state()
    return (time.perf_counter() - t0) / n


def pty_cycle(cycles: int, wire_timing: bool, per_transaction: bool = False) -> tuple[float, list[float]]:
    """Seconds per full bridge cycle against a stand-alone bus process, and (per_transaction)
    the mean seconds of each transaction of a cycle, in cycle order."""
    cmd = [sys.executable, "-m", "rexarm_sim", "bus", "serve", "--lockstep"] + (["--wire-timing"] if wire_timing else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        path = proc.stdout.readline().strip()
        # More tries than fast_profile's 10: on a loaded machine the bus process can stall for
        # longer than ten status timeouts; the retries are counted and printed.
        bridge = Bridge(dataclasses.replace(fast_profile(), retries=40), path)
        bridge.open()
        _cycles(bridge, 50)  # warm up
        times: list[float] = []
        if per_transaction:  # time each of the bridge's transactions (this instance only)
            inner = bridge._transact

            def timed(*a, **kw):
                t0 = time.perf_counter()
                try:
                    return inner(*a, **kw)
                finally:
                    times.append(time.perf_counter() - t0)

            bridge._transact = timed  # type: ignore[method-assign]
        dt = _cycles(bridge, cycles)
        if per_transaction:
            del bridge._transact  # the class's own again
        retries = bridge.stats["retries"]
        bridge.release_torque()
        bridge.close()
        if retries:
            print(f"    ({retries} retries during the run)")
        per = len(times) // cycles if times else 0
        return dt, [float(np.mean(times[k::per])) for k in range(per)] if per else []
    finally:
        proc.terminate()
        proc.wait(10)


def bench_cycle(cycles: int, breakdown: bool) -> None:
    prof = fast_profile()
    parts = wire_bytes(prof)
    total = sum(parts.values())
    bound_s = total * 10 / prof.baud
    print("1. full bridge cycle: 7 goals + speeds written, 7 positions + speeds + loads read")
    print("   bytes per cycle: " + ", ".join(f"{k} {v}" for k, v in parts.items()) + f"; total {total}")
    print(f"   1 Mbps lower bound: {bound_s * 1e3:.3f} ms per cycle = {1 / bound_s:.0f} Hz")
    measured = {}
    for wt in (True, False):
        measured[wt], _ = pty_cycle(cycles, wt)
        label = "with wire timing" if wt else "no wire timing (pty speed)"
        print(f"   measured {label}: {1 / measured[wt]:.0f} Hz ({measured[wt] * 1e3:.3f} ms), "
              f"{measured[wt] / bound_s:.2f}x the lower bound's period")
    if breakdown:
        tx_cycle_s, per_tx = pty_cycle(cycles, True, per_transaction=True)
        print_breakdown(cycles, bound_s, measured[True], measured[False], tx_cycle_s, per_tx, parts)


# --- where the time of a cycle goes -----------------------------------------------------------
class _MemorySerial:
    """A serial line whose far end is a VirtualBus in this process: no pty, no syscalls. With
    `canned`, each distinct instruction is answered by the bus once and replayed after that (the
    bus does not step in these cycles, so the replies are the same), leaving the bus model out."""

    def __init__(self, bus: VirtualBus, canned: bool) -> None:
        self.bus, self.rx, self.canned = bus, bytearray(), {} if canned else None
        self.log: list[bytes] | None = None  # when a list: every instruction written

    def write(self, data) -> int:
        data = bytes(data)
        if self.log is not None:
            self.log.append(data)
        reply = self.canned.get(data) if self.canned is not None else None
        if reply is None:
            reply = b"".join(r for p in self.bus._parser.feed(data) for _, r, _ in self.bus.handle(p))
            if self.canned is not None:
                self.canned[data] = reply
        self.rx += reply
        return len(data)

    def read(self, n: int) -> bytes:
        out = bytes(self.rx[:n])
        del self.rx[:n]
        return out


class _MemoryPort(Port):
    """The bridge's Port on a _MemorySerial: the SDK's calls, none of the syscalls."""

    def readPort(self, length: int) -> bytes:
        return self.ser.read(length)

    def writePort(self, packet) -> int:
        return self.ser.write(packet)

    def clearPort(self) -> None:
        pass


def memory_bridge(canned: bool) -> tuple[Bridge, VirtualBus]:
    """A connected bridge whose port is an in-process VirtualBus (see _MemorySerial)."""
    prof = fast_profile()
    bus = VirtualBus(profile=prof, clock_mode="lockstep")
    port = _MemoryPort("memory")
    port.ser, port.is_open, port.baudrate = _MemorySerial(bus, canned), True, prof.baud
    port.latency_timer_ms, port.tx_time_per_byte = prof.latency_timer_ms, 10_000.0 / prof.baud
    bridge = Bridge(prof, "memory")
    bridge.port = port
    connect(bridge)
    _cycles(bridge, 20)  # warm up (and fill the canned replies)
    return bridge, bus


#: cProfile's file groups for the client side of the cycle.
_GROUPS = (("dynamixel-sdk: packets built, checksum / CRC, status parsed", "dynamixel_sdk"),
           ("the bridge: transactions, retries, units, faults", "rexarm_sim"))


def _client_shares(bridge: Bridge, cycles: int) -> dict[str, float]:
    """Share of the client's CPU per group of files (cProfile own time; the in-memory port excluded)."""
    pr = cProfile.Profile()
    pr.enable()
    _cycles(bridge, cycles)
    pr.disable()
    own: dict[str, float] = {name: 0.0 for name, _ in _GROUPS}
    for (path, _, func), (_, _, tottime, _, _) in pstats.Stats(pr).stats.items():  # type: ignore[attr-defined]
        for name, key in _GROUPS:
            if key in path:
                own[name] += tottime
                break
    total = sum(own.values())
    return {k: v / total for k, v in own.items()}


def pty_hop_s(n: int = 2000) -> float:
    """Median seconds from a write on a pty's slave to its bytes read on the master (raw mode)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    times = []
    try:
        for _ in range(n):
            t0 = time.perf_counter()
            os.write(slave, b"\xff" * 12)
            os.read(master, 64)
            times.append(time.perf_counter() - t0)
    finally:
        os.close(master)
        os.close(slave)
    return float(np.median(times))


#: Pty hops a cycle waits for: the first sync write reaching the bus, the bulk read's last
#: status back (its instruction goes while the sync writes are on the wire), then the three
#: other reads' instruction there and status back.
_HOPS_PER_CYCLE = 8


def print_breakdown(cycles: int, bound_s: float, wire_s: float, pty_s: float, tx_cycle_s: float, per_tx: list[float],
                    parts: dict[str, int]) -> None:
    n = max(200, cycles // 2)
    client, _ = memory_bridge(canned=True)
    client_s = min(_cycles(client, n) for _ in range(3))
    shares = _client_shares(client, n)
    full, bus = memory_bridge(canned=False)
    full.port.ser.log = []
    _cycles(full, 1)
    packets = full.port.ser.log
    t0 = time.perf_counter()
    for _ in range(n):
        for pkt in packets:
            for p in bus._parser.feed(pkt):
                bus.handle(p)
    model_s = (time.perf_counter() - t0) / n
    rest_s = pty_s - client_s - model_s
    us = lambda x: f"{x * 1e6:7.0f} us"
    print("1b. where the time of a cycle goes (client and bus model timed in this process, no pty)")
    for name, share in shares.items():
        print(f"   {name:<62} {us(client_s * share)}")
    print(f"   {'virtual bus servo model: parse, execute, status packets':<62} {us(model_s)}   ({len(packets)} packets)")
    hop_s = pty_hop_s()
    print(f"   {'pty and the two processes: syscalls, wake-ups (the rest)':<62} {us(rest_s)}"
          f"   (one pty hop {hop_s * 1e6:.0f} us x {_HOPS_PER_CYCLE} hops a cycle waits for = {hop_s * _HOPS_PER_CYCLE * 1e6:.0f} us)")
    print(f"   {'= cycle without wire timing':<62} {us(pty_s)}")
    print(f"   {'1 Mbps wire time of the cycle (the lower bound)':<62} {us(bound_s)}")
    print(f"   {'cycle with wire timing':<62} {us(wire_s)} = wire + {(wire_s - bound_s) * 1e6:.0f} us not hidden under it")
    names = ["sync write 1.0 (no status)", "sync write 2.0 (no status)", "bulk read MX-28 x3 (*)", "read AX-12A id 4",
             "read AX-12A id 5", "sync read XL-320 x2"]
    wire = [parts["sync write 1.0"], parts["sync write 2.0"], parts["bulk read MX"] + parts["sync write 1.0"] + parts["sync write 2.0"],
            parts["reads AX"] / 2, parts["reads AX"] / 2, parts["sync read XL"]]
    if len(per_tx) == len(names):
        print(f"   per transaction with wire timing (a run of its own: {tx_cycle_s * 1e3:.3f} ms a cycle): "
              "time in the bridge's call / the packets' own wire time")
        for name, t, b in zip(names, per_tx, wire):
            print(f"      {name:<28} {us(t)} / {b * 10:4.0f} us")
        print(f"      {'between transactions':<28} {us(tx_cycle_s - sum(per_tx))}   (values to bytes, state decoded)")
        print("      (*) its wire time includes the two sync writes', which the bus sends first")


def bench_faults(seeds: int) -> None:
    print(f"2. pick and carry with drop=0.02, corrupt=0.005 on {seeds} seeds")
    ok = 0
    for seed in range(seeds):
        try:
            with virtual_arm(f"drop=0.02,corrupt=0.005,seed={seed}", blocks=[Block("cube", (0.15, 0.0, 0.0))]) as (bus, arm):
                lifted, xyz = pick_and_carry(arm, bus.twin)
                err_mm = 1e3 * float(np.linalg.norm(xyz[:2] - PLACE_XY_M))
                good = lifted > 0.05 and err_mm < 10 and xyz[2] < 0.02
                ok += good
                print(f"   seed {seed}: {'ok  ' if good else 'FAIL'} lifted {lifted * 1e3:.0f} mm, placed {err_mm:.1f} mm off; "
                      f"dropped {bus.stats['dropped']}, corrupted {bus.stats['corrupted']} of {bus.stats['replies']} status packets, "
                      f"{arm.bridge.stats['retries']} retries")
        except HardwareError as e:
            print(f"   seed {seed}: FAIL {e}")
    print(f"   succeeded on {ok}/{seeds} seeds")


def bench_estop() -> None:
    print("3. E-stop during a move (pressed from another thread at t = 1 s)")
    with virtual_arm() as (bus, arm):
        def press() -> None:
            while arm.now() < 1.0:
                time.sleep(0.001)
            arm.estop()

        threading.Thread(target=press, daemon=True).start()
        try:
            arm.set_speeds(np.full(6, 0.5))
            arm.set_positions(np.radians([90, 45, 45, 0, 0, 0]))
            arm.wait(5.0)
        except HardwareError as e:
            print(f"   run ended: {e}")
        (t_req, _), = arm.estop_log
        t_off = max(t for t, _, on in bus.torque_log if not on and t >= t_req - 1e-9)
        cyc = arm.profile.cycle_s
        print(f"   requested at {t_req:.3f} s, all 7 servos torque-off at {t_off:.3f} s (simulated): "
              f"{max(0.0, t_off - t_req) / cyc:.2f} control cycles of {cyc * 1e3:g} ms")
        w0, w1 = arm.estop_wall_s
        print(f"   wall clock from estop() to torque off confirmed by every servo: {(w1 - w0) * 1e3:.2f} ms "
              "(the check runs at every cycle boundary, so at most one cycle plus the release transaction)")


def _spin(stop) -> None:  # a busy process: the machine loaded
    while not stop.is_set():
        pass


def bench_estop_wall(presses: int = 20, load: int = 2) -> None:
    print(f"3b. E-stop on the wall clock (bus --realtime, as on the real arm), {presses} presses at random moments, "
          f"{load} busy processes beside it")
    import multiprocessing as mp

    stop = mp.Event()
    spinners = [mp.Process(target=_spin, args=(stop,), daemon=True) for _ in range(load)]
    for p in spinners:
        p.start()
    rng = np.random.default_rng(0)
    sent, confirmed = [], []
    prof = fast_profile()
    try:
        for _ in range(presses):
            bus = VirtualBus(realtime=True)
            path = bus.start()
            try:
                try:
                    arm = DynamixelArm(path, profile=prof)
                except HardwareError as e:  # the in-process bus thread starved by the load
                    print(f"   connect failed ({e}); press skipped")
                    continue
                with arm:
                    delay = float(rng.uniform(0.2, 0.4))
                    threading.Timer(delay, arm.estop).start()
                    arm.set_positions(np.radians([60, 30, 0, 0, 0, 0]))
                    t0 = time.perf_counter()
                    try:
                        arm.wait(2.0)
                        print(f"   press not seen: wait ended after {time.perf_counter() - t0:.2f} s")
                        continue
                    except HardwareError as e:
                        if arm.estop_wall_s is None:
                            print(f"   run ended by {e} before the press")
                            continue
                    w0, w1 = arm.estop_wall_s
                    if getattr(arm, "estop_sent_wall_s", None) is not None:  # (absent before the in-flight E-stop)
                        sent.append(arm.estop_sent_wall_s - w0)
                    confirmed.append(w1 - w0)
            finally:
                bus.stop()
    finally:
        stop.set()
        for p in spinners:
            p.join()
    cyc = prof.cycle_s
    for what, v in (("torque-off sent", sent), ("torque off confirmed by every servo", confirmed)):
        if not v:
            continue
        v = np.array(v)
        print(f"   estop() to {what}: median {np.median(v) * 1e3:.2f} ms, worst {v.max() * 1e3:.2f} ms "
              f"= {v.max() / cyc:.2f} control cycles of {cyc * 1e3:g} ms")


def bench_tracking() -> None:
    print("4. execute examples/course_waypoints.toml: max |error| deg per joint, hw (bridge) vs sim")
    wf = load_waypoints(ROOT / "examples" / "course_waypoints.toml")
    with SimArm() as arm:
        sim = execute_waypoints(arm, wf)
    with virtual_arm() as (bus, arm):
        hw = execute_waypoints(arm, wf)
    a, b = np.degrees(sim.max_abs_error_rad()), np.degrees(hw.max_abs_error_rad())
    ra, rb = np.degrees(sim.rms_error_rad()), np.degrees(hw.rms_error_rad())
    for j, x, y, u, w in zip(ARM_JOINTS, a, b, ra, rb):
        print(f"   {j:<9} max sim {x:.3f}  hw {y:.3f}   rms sim {u:.3f}  hw {w:.3f}")
    print(f"   wall time: sim {sim.wall_time_s:.2f} s, hw {hw.wall_time_s:.2f} s for {hw.sim_time_s:.2f} s simulated")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=2000)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--only", default="cycle,faults,estop,tracking")
    ap.add_argument("--breakdown", action="store_true", help="with cycle: where the time of a cycle goes (1b)")
    ap.add_argument("--presses", type=int, default=20, help="E-stop presses on the wall clock (3b)")
    ap.add_argument("--load", type=int, default=2, help="busy processes beside the E-stop presses (3b)")
    args = ap.parse_args()
    only = set(args.only.split(","))
    os.environ.setdefault("MUJOCO_GL", "egl")
    if "cycle" in only:
        bench_cycle(args.cycles, args.breakdown)
    if "faults" in only:
        bench_faults(args.seeds)
    if "estop" in only:
        bench_estop()
    if "estop" in only:
        bench_estop_wall(args.presses, args.load)
    if "tracking" in only:
        bench_tracking()


if __name__ == "__main__":
    main()
