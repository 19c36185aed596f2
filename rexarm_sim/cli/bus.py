"""``rexarm bus serve``: the virtual servo bus on a pseudo-terminal, backed by the twin.

The first line of output is the pty path (scripts read it); the bus then answers as servos
ids 1-7 until interrupted. Default clock: the wall clock, as on a real bus, so any Dynamixel
client sees its servos move; the first write to the clock device (the bridge does that) switches
to lockstep, said on stderr. --lockstep starts in lockstep; --realtime stays on the wall clock
and hides the clock device.
"""

from __future__ import annotations

import argparse
import signal
import sys

from ..dynamixel.faults import parse_faults
from ..dynamixel.profile import DEFAULT_PROFILE, load_profile
from ..dynamixel.virtual_bus import CLOCK_ID, VirtualBus
from ..twin import Twin
from .common import add_plant_option, plant_of


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bus", help="virtual Dynamixel bus backed by the twin")
    bsub = p.add_subparsers(dest="bus_command", required=True, metavar="ACTION")
    s = bsub.add_parser("serve", help="serve servos ids 1-7 on a pty (its path is the first output line)")
    s.add_argument("--faults", metavar="SPEC",
                   help="fault injection, e.g. drop=0.02,corrupt=0.005,latency_ms=1,overload,thermal,"
                        "inject=overload@2:1.5,seed=1")
    s.add_argument("--wire-timing", action="store_true", help="pace replies as a real 1 Mbps bus would")
    clk = s.add_mutually_exclusive_group()
    clk.add_argument("--realtime", action="store_true",
                     help="always advance the twin with wall-clock time; no clock device at id "
                          f"{CLOCK_ID} (default: wall clock until a client writes the clock device, then lockstep)")
    clk.add_argument("--lockstep", action="store_true",
                     help=f"advance the twin only when a client writes the clock device at id {CLOCK_ID}")
    s.add_argument("--profile", default=str(DEFAULT_PROFILE), help="hardware profile (default: hw/rexarm.toml)")
    add_plant_option(s)
    s.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    faults = parse_faults(args.faults)
    mode = "realtime" if args.realtime else "lockstep" if args.lockstep else "auto"
    plant = plant_of(args)
    bus = VirtualBus(Twin(plant=plant) if plant is not None else None, profile=load_profile(args.profile), faults=faults,
                     wire_timing=args.wire_timing, clock_mode=mode)
    bus.on_lockstep = lambda t_s: print(
        f"bus: a client wrote the clock device (id {CLOCK_ID}) at sim time {t_s:.3f} s: lockstep from now on "
        "(the twin advances only on its writes)", file=sys.stderr, flush=True)
    path = bus.open_pty()
    print(path, flush=True)
    ids = ", ".join(f"{j.id} {j.name} {j.model}" for j in bus.profile.joints)
    clock = {"realtime": "realtime (wall clock)", "lockstep": f"lockstep (clock device at id {CLOCK_ID})",
             "auto": f"wall clock until a client writes the clock device at id {CLOCK_ID}, then lockstep"}[mode]
    print(f"serving ids {ids}; clock {clock}; wire timing {'on' if args.wire_timing else 'off'}; "
          f"faults {args.faults or 'none'}", flush=True)
    for sig in (signal.SIGTERM, signal.SIGINT):  # SIGINT too: a background job starts with it ignored
        signal.signal(sig, lambda *_: bus.request_stop())
    try:
        bus.serve_forever()
    except KeyboardInterrupt:
        pass
    finally:
        print(f"bus stats: {bus.stats}; sim time {bus.twin.time_s:.3f} s", file=sys.stderr, flush=True)
        bus.stop()
    return 0
