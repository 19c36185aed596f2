"""``rexarm sysid excite|fit|shadow``: identify the plant from an arm's logs, and watch the arm
against its twin."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("sysid", help="system identification: excite the arm, fit the plant, shadow mode")
    ssub = p.add_subparsers(dest="sysid_command", required=True, metavar="ACTION")
    from . import sysid_excite, sysid_fit, sysid_shadow

    sysid_excite.add_parser(ssub)
    sysid_fit.add_parser(ssub)
    sysid_shadow.add_parser(ssub)
