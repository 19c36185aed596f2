"""A regression against a baseline: an earlier ``rexarm regress --json`` file."""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from ..errors import FileFormatError
from .report import Summary, summarize

__all__ = ["load_baseline", "regressions", "SUCCESS_TOLERANCE", "SCORE_TOLERANCE"]

#: Default tolerances: a task regresses when its success rate drops by more than this fraction
#: (0.05: 5 percentage points) ...
SUCCESS_TOLERANCE = 0.05
#: ... or its mean ground-truth score by more than this many points.
SCORE_TOLERANCE = 2.0


def load_baseline(path: str | Path) -> list[Summary]:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as e:
        raise FileFormatError(f"{path}: cannot read baseline file ({e.strerror})") from e
    except json.JSONDecodeError as e:
        raise FileFormatError(
            f"{path}: not valid JSON ({e.msg}, line {e.lineno}); a baseline is an earlier "
            "`rexarm regress --json` file"
        ) from e
    runs = doc.get("runs") if isinstance(doc, dict) else None
    need = {
        "task",
        "task_file",
        "controller",
        "seed",
        "success",
        "score",
        "max_score",
        "camera_score",
        "sim_time_s",
    }
    if (
        not isinstance(runs, list)
        or not runs
        or not all(isinstance(r, dict) and need <= set(r) for r in runs)
    ):
        raise FileFormatError(
            f'{path}: not a `rexarm regress --json` file (expected "runs": [...] with '
            f"{', '.join(sorted(need))})"
        )
    return summarize(runs)


def regressions(
    now: Sequence[Summary],
    before: Sequence[Summary],
    success_tol: float = SUCCESS_TOLERANCE,
    score_tol: float = SCORE_TOLERANCE,
) -> list[str]:
    """One line per task whose success rate or mean score dropped beyond the tolerances
    (tasks the baseline does not have are new, not regressions)."""
    old = {s.key: s for s in before}
    out = []
    for s in now:
        b = old.get(s.key)
        if b is None:
            continue
        who = f"{s.task} ({s.controller}, {s.world})"
        if s.success_rate < b.success_rate - success_tol - 1e-9:
            out.append(
                f"{who}: success rate {100 * s.success_rate:.0f} % (baseline {100 * b.success_rate:.0f} %, "
                f"tolerance {100 * success_tol:g} points)"
            )
        if s.mean_score < b.mean_score - score_tol - 1e-9:
            out.append(
                f"{who}: mean score {s.mean_score:.1f} (baseline {b.mean_score:.1f}, tolerance {score_tol:g})"
            )
    return out
