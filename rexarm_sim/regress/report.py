"""What a regression prints and writes: per-task summaries, the table, JUnit XML (GitHub and
GitLab test reports) and a markdown table for a pull request."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Summary", "summarize", "table", "markdown", "write_junit"]


@dataclass(frozen=True)
class Summary:
    """The runs of one (task file, controller, backend)."""

    task: str
    task_file: str
    controller: str
    backend: str
    runs: int
    successes: int
    mean_score: float
    max_score: float
    mean_camera_score: float
    mean_sim_time_s: float
    randomize: str = ""  # the runs' --randomize SPEC ("": nominal plant)
    speed: float = 1.0  # the runs' speed setting

    @property
    def key(self) -> tuple[str, str, str, str, float]:
        return (self.task_file, self.controller, self.backend, self.randomize, self.speed)

    @property
    def world(self) -> str:
        """The backend, and the randomisation and speed setting when not the defaults."""
        extra = [f"randomize {self.randomize}"] if self.randomize else []
        extra += [f"speed {self.speed:g}"] if self.speed != 1.0 else []
        return f"{self.backend} ({', '.join(extra)})" if extra else self.backend

    @property
    def success_rate(self) -> float:
        return self.successes / self.runs

    def as_dict(self) -> dict:
        return {
            "task": self.task,
            "task_file": self.task_file,
            "controller": self.controller,
            "backend": self.backend,
            "runs": self.runs,
            "successes": self.successes,
            "success_rate": round(self.success_rate, 4),
            "mean_score": round(self.mean_score, 2),
            "max_score": self.max_score,
            "mean_camera_score": round(self.mean_camera_score, 2),
            "mean_sim_time_s": round(self.mean_sim_time_s, 2),
            **({"randomize": self.randomize} if self.randomize else {}),
            **({"speed": self.speed} if self.speed != 1.0 else {}),
        }


def _key(r: dict) -> tuple[str, str, str, str, float]:
    return (r["task_file"], r["controller"], r.get("backend", "sim"), r.get("randomize", ""), r.get("speed", 1.0))


def summarize(runs: Sequence[dict]) -> list[Summary]:
    """One Summary per (task file, controller, backend), in the order they first appear."""
    groups: dict[tuple[str, str, str, str, float], list[dict]] = {}
    for r in runs:
        groups.setdefault(_key(r), []).append(r)
    out = []
    for (task_file, controller, backend, randomize, speed), rs in groups.items():
        n = len(rs)
        out.append(
            Summary(
                rs[0]["task"],
                task_file,
                controller,
                backend,
                n,
                sum(bool(r["success"]) for r in rs),
                sum(r["score"] for r in rs) / n,
                rs[0]["max_score"],
                sum(r["camera_score"] for r in rs) / n,
                sum(r["sim_time_s"] for r in rs) / n,
                randomize,
                speed,
            )
        )
    return out


def _controller_label(ref: str) -> str:
    return "built-in" if ref == "rexarm_sim.controllers:builtin" else ref


def _rows(summaries: Sequence[Summary]) -> list[list[str]]:
    return [
        [
            s.task,
            _controller_label(s.controller),
            s.world,
            f"{s.successes}/{s.runs} ({100 * s.success_rate:.0f} %)",
            f"{s.mean_score:.1f} / {s.max_score:g}",
            f"{s.mean_camera_score:.1f}",
            f"{s.mean_sim_time_s:.1f}",
        ]
        for s in summaries
    ]


_HEAD = ["task", "controller", "backend", "success", "mean score", "camera", "sim s"]


def table(summaries: Sequence[Summary]) -> str:
    """The per-task table, aligned for a terminal."""
    rows = [_HEAD, *_rows(summaries)]
    widths = [max(len(r[c]) for r in rows) for c in range(len(_HEAD))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows)


def markdown(
    summaries: Sequence[Summary], regressions: Sequence[str] = (), title: str = "rexarm regress"
) -> str:
    """A summary for a pull-request comment: the table, then the regressions (if compared)."""
    lines = [f"### {title}", "", "| " + " | ".join(_HEAD) + " |", "|" + "---|" * len(_HEAD)]
    lines += ["| " + " | ".join(v.replace("|", "\\|") for v in r) + " |" for r in _rows(summaries)]
    if regressions:
        lines += ["", f"**{len(regressions)} regression(s) against the baseline:**", ""]
        lines += [f"- {r}" for r in regressions]
    return "\n".join(lines) + "\n"


def write_junit(path: str | Path, runs: Sequence[dict], suite_name: str) -> None:
    """One testsuite per (task, controller, backend), one testcase per run; a failed run is a
    failure whose message is its reason."""
    from junitparser import Failure, JUnitXml, TestCase, TestSuite

    xml = JUnitXml(suite_name)
    suites: dict[tuple[str, str, str, str, float], TestSuite] = {}
    for r in runs:
        k = _key(r)
        if k not in suites:
            extra = ([f"randomize {k[3]}"] if k[3] else []) + ([f"speed {k[4]:g}"] if k[4] != 1.0 else [])
            world = ", ".join([k[2], *extra])
            suites[k] = TestSuite(f"{r['task']} [{_controller_label(r['controller'])}, {world}]")
        case = TestCase(
            f"seed {r['seed']}", classname=f"{suite_name}.{r['task']}", time=float(r["wall_time_s"])
        )
        if not r["success"]:
            reason = r["reason"] or "not a success"
            case.result = [Failure(reason, type_="RunFailed")]
            case.system_out = f"score {r['score']:g} / {r['max_score']:g}, camera {r['camera_score']:g}, sim {r['sim_time_s']:g} s"
        suites[k].add_testcase(case)
    for s in suites.values():
        s.update_statistics()
        xml.add_testsuite(s)
    xml.update_statistics()
    from ..cli.common import write_text

    write_text(path, xml.tostring().decode() if isinstance(xml.tostring(), bytes) else xml.tostring())
