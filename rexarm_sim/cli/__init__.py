"""The ``rexarm`` command. One module per sub-command; each adds its parser and runs.

Any RexarmError (bad input, unknown backend, unreachable pose) becomes one line on stderr and
exit code 2; Ctrl-C releases torque (the arm's context manager) and exits 130.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from ..errors import RexarmError
from . import bus, calibrate, execute, grab, hw, perceive, plot, regress, rehearse, teach, view

__all__ = ["main"]

_COMMANDS = (rehearse, regress, execute, teach, grab, calibrate, perceive, bus, hw, view, plot)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="rexarm", description="ROB 550 rexarm digital twin")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for mod in _COMMANDS:
        mod.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except RexarmError as e:
        print(f"rexarm {args.command}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"rexarm {args.command}: interrupted, torque released", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
