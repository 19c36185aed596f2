"""One-factor robustness sweeps: a task's runs at evenly spaced values of one plant key (or of
the controller's speed setting), the other keys nominal or drawn per seed, and what each
value's runs achieved.

Every value runs the same seeds, so with a randomisation each seed's other keys are drawn the
same at every value (each key has its own stream): the sweep compares like with like.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import FileFormatError
from .suite import RunSpec

__all__ = ["Vary", "parse_vary", "sweep_runs", "Point", "points", "plot_points", "SPEED", "MAX_VALUES"]

#: The factor name of the controller's speed setting (TaskInfo.speed_scale).
SPEED = "speed"
#: Most values one sweep may ask for.
MAX_VALUES = 50
_ACCEPTED = "KEY=LO:HI:N, e.g. blocks.friction=0.35:0.75:9 or speed=0.6:1.6:6"


@dataclass(frozen=True)
class Vary:
    """The factor: a plant key path (or ``speed``) and its values."""

    key: str
    values: tuple[float, ...]


def parse_vary(text: str) -> Vary:
    """``KEY=LO:HI:N``: N values from LO to HI, evenly spaced (N = 1: LO alone)."""
    key, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise FileFormatError(f"--vary {text!r}: expected {_ACCEPTED}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
        n = int(parts[2])
    except ValueError:
        raise FileFormatError(f"--vary {text!r}: LO and HI must be numbers and N an integer ({_ACCEPTED})") from None
    if not np.isfinite([lo, hi]).all() or lo > hi:
        raise FileFormatError(f"--vary {text!r}: need finite LO <= HI, got {lo:g} and {hi:g}")
    if not 1 <= n <= MAX_VALUES or (n > 1 and lo == hi):
        raise FileFormatError(f"--vary {text!r}: N must be 1-{MAX_VALUES} (and LO < HI for N > 1), got {n}")
    values = tuple(round(float(v), 6) for v in np.linspace(lo, hi, n))
    return Vary(key.strip(), values)


def sweep_runs(vary: Vary, task: str, seeds: Sequence[int], *, randomize: str | None, controller: str,
               backend: str, root: Path) -> list[RunSpec]:
    """The runs of a sweep, value by value, each value over every seed. Checks every value's
    plant (or speed) before any run: FileFormatError naming the value."""
    from ..control.pace import MAX_SCALE, MIN_SCALE
    from ..randomize import parse_spec

    runs = []
    for v in vary.values:
        if vary.key == SPEED:
            if not MIN_SCALE <= v <= MAX_SCALE:
                raise FileFormatError(f"--vary {SPEED}: {v:g} is outside the speed setting's {MIN_SCALE:g}-{MAX_SCALE:g}")
            spec, speed = randomize or "", v
        else:
            spec, speed = f"{randomize or 'none'},{vary.key}={v!r}", 1.0
            try:
                parse_spec(spec, root)
            except FileFormatError as e:
                raise FileFormatError(f"--vary {vary.key} at {v:g}: {e}") from e
        runs += [RunSpec(task, s, controller, backend, str(root), spec, speed) for s in seeds]
    return runs


@dataclass(frozen=True)
class Point:
    """One value's runs."""

    value: float
    runs: int
    successes: int
    mean_score: float
    max_score: float
    mean_camera_score: float
    mean_sim_time_s: float

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs

    def as_dict(self) -> dict:
        return {"value": self.value, "runs": self.runs, "successes": self.successes,
                "success_rate": round(self.success_rate, 4), "mean_score": round(self.mean_score, 2),
                "max_score": self.max_score, "mean_camera_score": round(self.mean_camera_score, 2),
                "mean_sim_time_s": round(self.mean_sim_time_s, 2)}


def points(vary: Vary, rows: Sequence[dict]) -> list[Point]:
    """Each value's summary, from the rows of sweep_runs (value by value, same seeds each)."""
    per = len(rows) // len(vary.values)
    out = []
    for i, v in enumerate(vary.values):
        rs = rows[i * per : (i + 1) * per]
        n = len(rs)
        out.append(Point(v, n, sum(bool(r["success"]) for r in rs), sum(r["score"] for r in rs) / n,
                         rs[0]["max_score"], sum(r["camera_score"] for r in rs) / n,
                         sum(r["sim_time_s"] for r in rs) / n))
    return out


def plot_points(path: str | Path, vary: Vary, pts: Sequence[Point], title: str) -> None:
    """Success rate and mean score against the factor, as a PNG (written atomically)."""
    import io

    import matplotlib

    matplotlib.use("Agg")  # files only: no display needed
    import matplotlib.pyplot as plt

    from ..cli.common import write_bytes

    x = [p.value for p in pts]
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=100)
    ax.plot(x, [100 * p.success_rate for p in pts], "o-", color="tab:blue", label="success rate")
    ax.set_xlabel(vary.key + (" (multiple of the designed speeds)" if vary.key == SPEED else ""))
    ax.set_ylabel("success rate [%]", color="tab:blue")
    ax.set_ylim(-5, 105)
    ax2 = ax.twinx()
    ax2.plot(x, [p.mean_score for p in pts], "s--", color="tab:orange", label="mean score")
    ax2.set_ylabel(f"mean score (of {pts[0].max_score:g})", color="tab:orange")
    ax2.set_ylim(-0.05 * pts[0].max_score, 1.05 * pts[0].max_score)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    write_bytes(path, buf.getvalue())
