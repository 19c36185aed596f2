"""``rexarm sysid shadow``: waypoints on the arm with a twin driven alongside (placeholder)."""

from __future__ import annotations

import argparse


def add_parser(sub: argparse._SubParsersAction) -> None:
    """Adds ``shadow`` to the ``rexarm sysid`` actions."""
