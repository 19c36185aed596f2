"""Bridge logs: every control cycle of a command run through the Dynamixel bridge, and the
camera looks taken meanwhile, in one HDF5 file.

HDF5 because MATLAB (``h5read``), HDFView, pandas and h5py all open it, it holds the cycle
table and the camera frames in one file, and it appends in chunks, so an hour-long log never
sits in memory. Layout (every array in JOINTS order, SI units):

    /cycles/t_s, wall_s              (N,)     backend clock, wall clock [s]
    /cycles/goal_rad, speed_rad_s    (N, 7)   commanded goal and moving speed in force
    /cycles/command_t_s              (N, 7)   backend clock when each was last written [s]
    /cycles/torque_limit             (N, 7)   torque-limit register [fraction of stall]
    /cycles/torque_on                (N,)     torque enabled
    /cycles/q_rad, qd_rad_s, load    (N, 7)   measured position, speed, load [fraction]
    /cycles/voltage_v                (N, 7)   NaN on cycles that did not read it
    /looks/t_s (M,), q_rad (M, 7), rgb (M, 480, 640, 3) uint8, depth_raw (M, 480, 640) uint16

Attributes on the root: format, joints, servo ids and models, cycle [s], the backend, (on a
virtual bus) the plant's source, and the goals in force when logging started. The file is written under a temporary name and renamed
when the log closes, so an interrupted run leaves no half-written log.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import BackendError, FileFormatError
from ..robot import JOINTS

__all__ = ["BridgeLog", "LogData", "open_bridge_log", "read_log", "LOG_FORMAT"]

LOG_FORMAT = "rexarm-bridge-log/1"
_CHUNK = 512  # cycles per HDF5 chunk and per flush (~10 s at 50 Hz)
_CYCLE_COLUMNS = {  # name: width (0 = one value per cycle)
    "t_s": 0,
    "wall_s": 0,
    "command_t_s": 7,
    "goal_rad": 7,
    "speed_rad_s": 7,
    "torque_limit": 7,
    "torque_on": 0,
    "q_rad": 7,
    "qd_rad_s": 7,
    "load": 7,
    "voltage_v": 7,
}


class BridgeLog:
    """Appends cycles and looks to an HDF5 log; a context manager (closing renames it into place)."""

    def __init__(
        self,
        path: str | Path,
        *,
        servo_ids: list[int],
        servo_models: list[str],
        cycle_s: float,
        backend: str,
        plant: str = "",
    ) -> None:
        import h5py

        self.path = Path(path)
        self._tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.tmp")
        try:
            self._f = h5py.File(self._tmp, "w")
        except OSError as e:
            raise FileFormatError(f"{self.path}: cannot write the log ({e})") from e
        a = self._f.attrs
        a["format"], a["joints"], a["servo_ids"], a["servo_models"] = (
            LOG_FORMAT,
            list(JOINTS),
            servo_ids,
            servo_models,
        )
        a["cycle_s"], a["backend"], a["plant"] = cycle_s, backend, plant
        a["started_utc"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        g = self._f.create_group("cycles")
        for name, width in _CYCLE_COLUMNS.items():
            shape, dtype = ((0, width), (None, width)) if width else ((0,), (None,)), "f8"
            g.create_dataset(
                name, shape=shape[0], maxshape=shape[1], chunks=(_CHUNK, *shape[0][1:]), dtype=dtype
            )
        looks = self._f.create_group("looks")
        looks.create_dataset("t_s", shape=(0,), maxshape=(None,), dtype="f8")
        looks.create_dataset("q_rad", shape=(0, 7), maxshape=(None, 7), dtype="f8")
        looks.create_dataset(
            "rgb",
            shape=(0, 480, 640, 3),
            maxshape=(None, 480, 640, 3),
            chunks=(1, 480, 640, 3),
            dtype="u1",
            compression="gzip",
            compression_opts=1,
        )
        looks.create_dataset(
            "depth_raw",
            shape=(0, 480, 640),
            maxshape=(None, 480, 640),
            chunks=(1, 480, 640),
            dtype="u2",
            compression="gzip",
            compression_opts=1,
        )
        self._rows: dict[str, list] = {k: [] for k in _CYCLE_COLUMNS}
        self.cycles = 0
        self.looks = 0
        self._closed = False

    def start(self, goal_rad: np.ndarray) -> None:
        """The goals in force when logging starts (the servos' setpoints before any logged command)."""
        self._f.attrs["start_goal_rad"] = np.asarray(goal_rad, dtype=float)

    def cycle(
        self,
        *,
        t_s: float,
        command_t_s: float,
        goal_rad: np.ndarray,
        speed_rad_s: np.ndarray,
        torque_limit: np.ndarray,
        torque_on: bool,
        q_rad: np.ndarray,
        qd_rad_s: np.ndarray,
        load: np.ndarray,
        voltage_v: np.ndarray,
    ) -> None:
        """One control cycle: what was commanded and what every servo reported. A second read
        at the same clock time replaces the first (the latest commands of that instant)."""
        if self._closed:
            return
        if self._rows["t_s"] and float(self._rows["t_s"][-1]) >= t_s:
            for rows in self._rows.values():
                rows.pop()
            self.cycles -= 1
        row = {
            "t_s": t_s,
            "wall_s": time.time(),
            "command_t_s": command_t_s,
            "goal_rad": goal_rad,
            "speed_rad_s": speed_rad_s,
            "torque_limit": torque_limit,
            "torque_on": float(torque_on),
            "q_rad": q_rad,
            "qd_rad_s": qd_rad_s,
            "load": load,
            "voltage_v": voltage_v,
        }
        for k, v in row.items():
            self._rows[k].append(np.array(v, dtype=float))
        self.cycles += 1
        if len(self._rows["t_s"]) > _CHUNK:
            self._flush(keep_last=True)

    def look(self, t_s: float, q_rad: np.ndarray, rgb: np.ndarray, depth_raw: np.ndarray) -> None:
        """A camera frame taken at t_s with the arm reading q_rad."""
        if self._closed:
            return
        g = self._f["looks"]
        for name, value in (("t_s", t_s), ("q_rad", q_rad), ("rgb", rgb), ("depth_raw", depth_raw)):
            d = g[name]
            d.resize(d.shape[0] + 1, axis=0)
            d[-1] = value
        self.looks += 1

    def _flush(self, keep_last: bool = False) -> None:
        """Write the buffered cycles (but the last, which a read at the same time may replace)."""
        n = len(self._rows["t_s"]) - int(keep_last)
        if n <= 0:
            return
        g = self._f["cycles"]
        for k, rows in self._rows.items():
            d = g[k]
            d.resize(d.shape[0] + n, axis=0)
            d[-n:] = np.stack(rows[:n])
            del rows[:n]
        self._f.flush()

    def close(self, keep: bool = True) -> None:
        """Finish the file and move it into place (``keep=False``: discard it)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._flush()
            self._f.attrs["cycles"], self._f.attrs["looks"] = self.cycles, self.looks
        finally:
            self._f.close()
        if keep:
            os.replace(self._tmp, self.path)
        else:
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> BridgeLog:
        return self

    def __exit__(self, exc_type: object, exc: BaseException | None, tb: object) -> None:
        self.close()  # an interrupted command keeps what it logged: the cycles up to the stop are data


def open_bridge_log(arm, path: str | Path, plant=None) -> BridgeLog:  # noqa: ANN001 (a DynamixelArm, a Plant)
    """A BridgeLog at ``path`` attached to an hw arm: every control cycle from now on."""
    if getattr(arm, "backend", "") != "hw":
        raise BackendError(
            f"a bridge log records the Dynamixel bridge's cycles: it needs --backend hw, got {arm.backend}"
        )
    log = BridgeLog(
        path,
        servo_ids=[j.id for j in arm.profile.joints],
        servo_models=[j.model for j in arm.profile.joints],
        cycle_s=arm.profile.cycle_s,
        backend=arm.describe(),
        plant=plant.source if plant else "",
    )
    arm.attach_log(log)
    return log


@dataclass(frozen=True)
class LogData:
    """A bridge log read back (arrays as in the file)."""

    path: Path
    t_s: np.ndarray
    command_t_s: np.ndarray
    goal_rad: np.ndarray
    speed_rad_s: np.ndarray
    torque_limit: np.ndarray
    torque_on: np.ndarray
    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    load: np.ndarray
    voltage_v: np.ndarray
    look_t_s: np.ndarray
    look_q_rad: np.ndarray
    look_rgb: np.ndarray
    look_depth_raw: np.ndarray
    servo_ids: tuple[int, ...]
    cycle_s: float
    plant: str
    backend: str
    start_goal_rad: np.ndarray

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0]) if self.t_s.size else 0.0


def read_log(path: str | Path, *, expected_ids: list[int] | None = None) -> LogData:
    """A bridge log; FileFormatError naming the problem when it is not one, is truncated, or
    comes from another arm (joint names or servo ids that differ from ``expected_ids``)."""
    import h5py

    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"{path}: no such log file")
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        with path.open("rb") as raw:
            hdf5 = raw.read(8) == b"\x89HDF\r\n\x1a\n"
        if hdf5:  # the file of a run that was killed before it closed its log
            raise FileFormatError(f"{path}: truncated log (an HDF5 file that was never closed: {e})") from e
        raise FileFormatError(
            f"{path}: not an HDF5 bridge log (the files --log and `sysid excite` write)"
        ) from e
    with f:
        a = f.attrs
        if a.get("format") != LOG_FORMAT:
            raise FileFormatError(
                f"{path}: not a bridge log (format {a.get('format')!r}, accepted: {LOG_FORMAT!r})"
            )
        joints = [str(j) for j in a.get("joints", [])]
        if joints != list(JOINTS):
            raise FileFormatError(
                f"{path}: a log of another arm: joints {joints}, this arm has {list(JOINTS)}"
            )
        ids = [int(i) for i in a.get("servo_ids", [])]
        if expected_ids is not None and ids != list(expected_ids):
            raise FileFormatError(
                f"{path}: a log of another arm: servo ids {ids}, the profile has {list(expected_ids)}"
            )
        if "cycles" not in a:
            raise FileFormatError(
                f"{path}: truncated log (it was not closed: the run that wrote it did not finish)"
            )
        try:
            cyc = {k: f["cycles"][k][()] for k in _CYCLE_COLUMNS}
            looks = f["looks"]
            look = {k: looks[k][()] for k in ("t_s", "q_rad", "rgb", "depth_raw")}
        except KeyError as e:
            raise FileFormatError(f"{path}: truncated log: missing {e}") from e
        n = cyc["t_s"].shape[0]
        if n != int(a["cycles"]) or any(v.shape[0] != n for v in cyc.values()):
            raise FileFormatError(f"{path}: truncated log: {n} cycles of the {int(a['cycles'])} it recorded")
        if n and np.any(np.diff(cyc["t_s"]) <= 0):
            raise FileFormatError(f"{path}: the cycles' times do not increase (a damaged log)")
        return LogData(
            path,
            cyc["t_s"],
            cyc["command_t_s"],
            cyc["goal_rad"],
            cyc["speed_rad_s"],
            cyc["torque_limit"],
            cyc["torque_on"] > 0.5,
            cyc["q_rad"],
            cyc["qd_rad_s"],
            cyc["load"],
            cyc["voltage_v"],
            look["t_s"],
            look["q_rad"],
            look["rgb"],
            look["depth_raw"],
            tuple(ids),
            float(a["cycle_s"]),
            str(a.get("plant", "")),
            str(a.get("backend", "")),
            np.asarray(a.get("start_goal_rad", cyc["goal_rad"][0] if n else np.zeros(7)), dtype=float),
        )
