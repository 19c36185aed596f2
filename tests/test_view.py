"""Viewers on a headless machine: `rexarm view` and --view on rehearse, perceive and execute stop
before any work with one line and exit 2 (no traceback, no recording left behind); a missing
rerun executable is named."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from rexarm_sim import record
from rexarm_sim.record import Recorder, ViewerUnavailable

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = {
    "view": ["view"],
    "view --task": ["view", "--task", str(ROOT / "tasks" / "line_em_up.toml")],
    "rehearse": ["rehearse", str(ROOT / "tasks" / "pick_n_stack.toml"), "--view"],
    "perceive": ["perceive", "--layout", str(ROOT / "examples" / "stacks_layout.toml"), "--view"],
    "execute": ["execute", str(ROOT / "examples" / "course_waypoints.toml"), "--view"],
}


def _headless_env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env | extra


def _rexarm(args: list[str], env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rexarm_sim", *args], capture_output=True, text=True, env=env, cwd=cwd, timeout=120)


@pytest.mark.parametrize("name", list(COMMANDS))
def test_no_display_is_one_line_and_exit_2(tmp_path, name):
    args = COMMANDS[name] + (["--record", str(tmp_path / "r.rrd")] if "--view" in COMMANDS[name] else [])
    p = _rexarm(args, _headless_env(), tmp_path)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr
    assert "needs a desktop" in lines[0] and "DISPLAY" in lines[0], lines[0]
    assert not (tmp_path / "r.rrd").exists() and list(tmp_path.iterdir()) == [], "nothing written before the check"
    assert p.stdout == "", "the check comes before any work"


@pytest.mark.parametrize("args, message", [
    (["view", "--scene", "/no/such/scene.xml"], "scene file not found"),
    (["view", "--layout", "/no/such/layout.toml"], "cannot read layout file"),
])
def test_bad_view_input_is_named_before_the_display(tmp_path, args, message):
    p = _rexarm(args, _headless_env(), tmp_path)
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1 and message in p.stderr, p.stderr


def test_display_that_is_not_there_is_one_line(tmp_path):
    p = _rexarm(["view"], _headless_env(DISPLAY=":97"), tmp_path)  # no X server answers on :97
    assert p.returncode == 2, (p.stdout, p.stderr)
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot open a window" in lines[0] and "':97'" in lines[0], p.stderr


def test_missing_rerun_executable_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.setattr(sys, "executable", str(tmp_path / "bin" / "python"))
    with pytest.raises(ViewerUnavailable, match="rerun viewer executable was not found"):
        record.rerun_viewer()
    with pytest.raises(ViewerUnavailable):
        Recorder(tmp_path / "r.rrd", spawn=True)
    assert list(tmp_path.iterdir()) == [], "no recording started"


def test_viewer_found_beside_python_or_on_path(tmp_path, monkeypatch):
    monkeypatch.setenv("DISPLAY", ":0")
    exe = tmp_path / "bin" / "rerun"
    exe.parent.mkdir()
    exe.write_text("#!/bin/sh\n")
    exe.chmod(0o755)
    monkeypatch.setattr(sys, "executable", str(tmp_path / "bin" / "python"))
    assert record.rerun_viewer() == str(exe)
    monkeypatch.setattr(sys, "executable", str(tmp_path / "elsewhere" / "python"))
    monkeypatch.setenv("PATH", str(exe.parent))
    assert record.rerun_viewer() == str(exe)


def test_viewer_gone_at_close_is_one_error_and_the_file_is_kept(tmp_path, monkeypatch):
    """A live viewer that was closed, or died at start (a GPU it cannot use), breaks the gRPC
    sink: close() still puts the recording in place, then says so as one ViewerUnavailable."""
    path = tmp_path / "r.rrd"
    rec = Recorder(path)
    rec.set_time(0.0)
    rec.log_state("idle", "detect", "")

    def severed(**_: object) -> None:
        raise RuntimeError("gRPC connection severed: Failed to send messages\nmore detail")

    monkeypatch.setattr(rec._rec, "flush", severed)
    with pytest.raises(ViewerUnavailable, match=r"went away or could not start \(gRPC connection severed: Failed to send messages\); the recording is complete in"):
        rec.close()
    assert path.is_file() and [p.name for p in tmp_path.iterdir()] == ["r.rrd"]
    rerun = Path(sys.executable).parent / "rerun"
    if rerun.exists():
        v = subprocess.run([str(rerun), "rrd", "verify", "--check-footers=false", str(path)], capture_output=True, text=True, timeout=60)
        assert v.returncode == 0, v.stderr
