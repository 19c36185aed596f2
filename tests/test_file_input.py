"""Input files that used to slip through: not UTF-8, a calibration lacking a table or a key,
a waypoint speed beyond the servos. Each gets one line and exit 2 from the CLI, or a note."""

import math
import re
from pathlib import Path

import pytest

from rexarm_sim.cli import main
from rexarm_sim.dynamixel.profile import load_profile
from rexarm_sim.errors import FileFormatError
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import load_calibration
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.waypoints import MAX_SPEED_RAD_S, load_waypoints
from rexarm_sim.workcell import BLOCK_COLOURS

ROOT = Path(__file__).resolve().parents[1]
TWIN_CAL = ROOT / "models" / "rexarm" / "twin_calibration.toml"

#: Every file parser with a valid file: (loader, example).
LOADERS = {
    "layout": (load_layout, ROOT / "examples" / "table_v_layout.toml"),
    "task": (load_task, ROOT / "tasks" / "pick_n_stack.toml"),
    "waypoints": (load_waypoints, ROOT / "examples" / "course_waypoints.toml"),
    "calibration": (load_calibration, TWIN_CAL),
    "profile": (load_profile, ROOT / "hw" / "rexarm.toml"),
}

ENCODINGS = {
    "utf-16": lambda text: text.encode("utf-16"),  # with BOM, as Notepad's "Unicode"
    "utf-16-le without BOM": lambda text: text.encode("utf-16-le"),
    "latin-1": lambda text: ("# Kalibrierung f\u00fcr den Arm\n" + text).encode("latin-1"),
    "binary": lambda text: bytes(range(256)) * 4,
    "png": lambda text: b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR",
}


@pytest.mark.parametrize("enc", sorted(ENCODINGS))
@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_file_that_is_not_utf8_is_a_one_line_file_format_error(tmp_path, kind, enc):
    load, example = LOADERS[kind]
    f = tmp_path / "bad.toml"
    f.write_bytes(ENCODINGS[enc](example.read_text()))
    with pytest.raises(FileFormatError) as e:
        load(f)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith(str(f))
    assert re.search(r"UTF-16|not UTF-8|binary", msg), msg


def test_a_utf8_file_with_a_bom_still_parses(tmp_path):
    load, example = LOADERS["waypoints"]
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + example.read_bytes())
    assert len(load(f).waypoints) == len(load(example).waypoints)


@pytest.mark.parametrize("argv", [
    ["execute", "{f}"],
    ["perceive", "--layout", "{f}"],
    ["rehearse", "{f}"],
    ["perceive", "--layout", str(ROOT / "examples" / "table_v_layout.toml"), "--calibration", "{f}"],
])
def test_cli_reports_a_utf16_file_in_one_line_exit_2(tmp_path, capsys, argv):
    f = tmp_path / "notepad.toml"
    f.write_bytes("[settings]\nspeed_deg_s = 10\n".encode("utf-16"))
    assert main([a.format(f=f) for a in argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "UTF-16" in err[0] and str(f) in err[0], err


# --- calibration: every table and key ----------------------------------------------------------
def _without_line(text: str, start: str) -> str:
    lines = text.splitlines(keepends=True)
    assert any(l.startswith(start) for l in lines), start
    return "".join(l for l in lines if not l.startswith(start))


def _without_table(text: str, table: str) -> str:
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if line.startswith("["):
            skip = line.startswith(f"[{table}]")
        if not skip:
            out.append(line)
    return "".join(out)


CAL_TEXT = TWIN_CAL.read_text()
CAL_BAD = {
    **{f"no {c}": (_without_line(CAL_TEXT, f"{c} = "), rf"\[colours\] lacks {c} ") for c in BLOCK_COLOURS},
    "no colours table": (_without_table(CAL_TEXT, "colours"), r"missing \[colours\] table"),
    "no depth c": (_without_line(CAL_TEXT, "c = "), r"\[depth\] lacks c "),
    "no dist": (_without_line(CAL_TEXT, "dist = "), r"\[intrinsics\] lacks dist "),
    "no R": (_without_line(CAL_TEXT, "R = "), r"\[extrinsics\] lacks R "),
    "no corners plane": (_without_line(CAL_TEXT, "plane = "), r"\[corners\] lacks plane "),
    "corners method without corners": (
        _without_table(CAL_TEXT, "corners").replace('method = "pnp"', 'method = "corners"'), r"needs a \[corners\] table"),
    "unknown table": (CAL_TEXT + "\n[extra]\nx = 1\n", r"unknown key 'extra'"),
    "unknown key": (CAL_TEXT.replace("a_m = ", "scale = 1\na_m = "), r"\[depth\] unknown key 'scale'"),
    "colour out of range": (CAL_TEXT.replace("red = [143,", "red = [300,"), r"red must be \[r, g, b\] with integers 0..255"),
    "colour as text": (CAL_TEXT.replace("red = [143, 34, 43]", 'red = "#8f222b"'), r"red must be \[r, g, b\]"),
    "depth as text": (CAL_TEXT.replace("a_m = 0.1236", 'a_m = "0.1236"'), r"\[depth\] a_m, b and c must be finite numbers"),
    "K of strings": (CAL_TEXT.replace("K = [[525.8602689", 'K = [["525.8602689"'), r"\[intrinsics\] K must be numbers"),
    "ragged K": (CAL_TEXT.replace("[0, 0, 1]]", "[0, 1]]"), r"K must be a rectangular array"),
    "corner plane shape": (CAL_TEXT.replace("plane = [", "plane = [1, "), r"corner_plane must be a finite 3 array"),
}


@pytest.mark.parametrize("case", sorted(CAL_BAD))
def test_a_calibration_lacking_or_mangling_a_table_or_key_is_refused(tmp_path, case):
    text, pattern = CAL_BAD[case]
    f = tmp_path / "cal.toml"
    f.write_text(text)
    with pytest.raises(FileFormatError) as e:
        load_calibration(f)
    assert "\n" not in str(e.value) and re.search(pattern, str(e.value)), str(e.value)


def test_the_shipped_calibrations_have_every_colour():
    for f in (TWIN_CAL, ROOT / "hw" / "calibration" / "kinect.toml"):
        assert set(load_calibration(f).colours) == set(BLOCK_COLOURS)


# --- waypoint speed beyond the servos --------------------------------------------------------
WAYPOINTS = """[settings]
speed_deg_s = {speed}
pause_s = 0

[[waypoint]]
q_deg = [10, 0, 0, 0, 0, 0]
"""


def test_a_waypoint_speed_beyond_the_servos_is_clipped_with_a_note(tmp_path):
    f = tmp_path / "fast.toml"
    f.write_text(WAYPOINTS.format(speed="1e9"))
    wf = load_waypoints(f)
    assert wf.speed_rad_s == MAX_SPEED_RAD_S
    assert math.degrees(MAX_SPEED_RAD_S) == pytest.approx(330.0)  # MX-28: 55 rpm
    assert f"{f}:2: speed_deg_s 1e+09 is beyond the MX-28's no-load speed (330 deg/s" in wf.note
    f.write_text(WAYPOINTS.format(speed="300"))
    assert load_waypoints(f).note == "" and load_waypoints(f).speed_rad_s == pytest.approx(math.radians(300))


@pytest.mark.parametrize("how", ["file", "option"])
def test_execute_prints_the_speed_note_and_plans_at_the_cap(tmp_path, capsys, how):
    f = tmp_path / "fast.toml"
    f.write_text(WAYPOINTS.format(speed="1e9" if how == "file" else "30"))
    extra = ["--speed-deg-s", "1e9"] if how == "option" else []
    assert main(["execute", str(f), *extra]) == 0
    out, err = capsys.readouterr()
    where = "--speed-deg-s" if how == "option" else f"{f}:2"
    assert f"note: {where}: speed_deg_s 1e+09 is beyond the MX-28's no-load speed" in err
    assert "v_max 330 deg/s" in out


def test_execute_refuses_a_speed_that_is_not_a_number(tmp_path, capsys):
    f = tmp_path / "w.toml"
    f.write_text(WAYPOINTS.format(speed="30"))
    assert main(["execute", str(f), "--speed-deg-s", "nan"]) == 2
    assert "--speed-deg-s must be a finite number > 0" in capsys.readouterr().err
