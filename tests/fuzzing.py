"""Shared by the fuzz tests: one hypothesis settings profile (bounded, no deadline, no example
database, derandomised), a scale for longer local runs, and the tallies printed at the end of the session.

REXARM_FUZZ_SCALE=10 pytest tests/test_fuzz_*.py runs ten times the CI counts;
REXARM_FUZZ_RANDOM=1 draws new examples (with pytest's --hypothesis-seed=N, a given draw).
"""

from __future__ import annotations

import os
from collections import Counter, defaultdict

from hypothesis import HealthCheck, settings

SCALE = float(os.environ.get("REXARM_FUZZ_SCALE", "1"))

settings.register_profile(
    "rexarm-fuzz",
    deadline=None,
    # The same examples on every run: a CI job passes or fails by the code, not by the draw (a
    # random draw that fails can spend many minutes shrinking). REXARM_FUZZ_RANDOM=1 draws afresh.
    derandomize=os.environ.get("REXARM_FUZZ_RANDOM", "") != "1",
    database=None,  # CI starts clean; a failure prints its reproducing example
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large],
)

#: target -> outcome -> count; printed by conftest's terminal summary.
TALLIES: dict[str, Counter] = defaultdict(Counter)


def examples(n: int) -> settings:
    """The fuzz profile with n examples (times REXARM_FUZZ_SCALE)."""
    return settings(settings.get_profile("rexarm-fuzz"), max_examples=max(1, round(n * SCALE)))


def tally(target: str, outcome: str) -> None:
    TALLIES[target][outcome] += 1


def summary_lines() -> list[str]:
    return [f"{target}: {', '.join(f'{k} {v}' for k, v in sorted(c.items()))}" for target, c in sorted(TALLIES.items())]
