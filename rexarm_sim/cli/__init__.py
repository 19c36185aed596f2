"""The ``rexarm`` command. One module per sub-command; each adds its parser and runs.

Any RexarmError (bad input, unknown backend, unreachable pose) becomes one line on stderr and
exit code 2; Ctrl-C or SIGTERM releases torque (the arm's context manager), leaves each output
file complete or absent (they are written under a temporary name and renamed), and exits 130.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from collections.abc import Sequence

from ..errors import RexarmError
from .common import restore_terminals
from . import bus, calibrate, execute, grab, hw, perceive, plot, regress, rehearse, robustness, sysid, teach, view

__all__ = ["main"]

_COMMANDS = (rehearse, regress, robustness, execute, teach, grab, calibrate, perceive, bus, hw, view, plot, sysid)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rexarm", description="ROB 550 rexarm digital twin")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in _COMMANDS:
        mod.add_parser(sub)
    return parser


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived: raised in the main thread so that it takes Ctrl-C's path."""


def _on_sigterm(signum: int, frame: object) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second one must not cut the torque release short
    raise Terminated("SIGTERM")


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    in_main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if in_main else None
    try:
        return int(args.run(args) or 0)
    except RexarmError as e:
        print(f"rexarm {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as e:
        how = " by SIGTERM" if isinstance(e, Terminated) else ""
        print(f"rexarm {args.command}: interrupted{how}, torque released", file=sys.stderr)
        return 130
    finally:
        restore_terminals()
        if in_main and previous is not None:  # None: a handler set outside Python, left as it is
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
