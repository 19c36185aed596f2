"""The hardware profile (hw/rexarm.toml) -> frozen dataclasses, checked against the MJCF.

Parsed once at the edge; everything below works on `HardwareProfile`. A malformed file or one
that disagrees with the model (joint names, order, ranges) raises FileFormatError listing every
difference, so the bridge refuses to start rather than drive a servo with the wrong limits.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import mujoco

from ..errors import FileFormatError
from ..files import read_text
from ..robot import SERVO_MODELS
from ..workcell import ROBOT_XML
from .units import JointUnits

__all__ = ["JointProfile", "HardwareProfile", "load_profile", "DEFAULT_PROFILE", "STANDARD_BAUDS", "model_joint_ranges"]

#: The shipped profile of the course arm.
DEFAULT_PROFILE = Path(__file__).resolve().parents[2] / "hw" / "rexarm.toml"
#: Baud rates dynamixel-sdk's PortHandler accepts (port_handler.getCFlagBaud).
STANDARD_BAUDS = (9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, 921600,
                  1000000, 1152000, 2000000, 2500000, 3000000, 3500000, 4000000)
#: Tolerance when comparing profile limits with the MJCF ranges [deg].
LIMIT_TOL_DEG = 0.05

_TOP_KEYS = {"port", "baud", "latency_timer_ms", "cycle_s", "telemetry_every", "retries", "retry_window_s", "return_delay_us", "joints"}
_JOINT_KEYS = {"model", "id", "protocol", "direction", "zero_ticks", "lower_deg", "upper_deg"}


@dataclass(frozen=True)
class JointProfile:
    """One servo as mounted on the arm."""

    name: str
    model: str
    id: int
    protocol: float
    direction: int
    zero_ticks: int
    lower_rad: float
    upper_rad: float

    @cached_property
    def units(self) -> JointUnits:
        return JointUnits(self.model, self.direction, self.zero_ticks)

    def label(self) -> str:
        return f"{self.name} (id {self.id})"


@dataclass(frozen=True)
class HardwareProfile:
    """Port, baud and the servo map; timing of the bridge's control cycle."""

    path: Path
    port: str
    baud: int
    joints: tuple[JointProfile, ...]
    cycle_s: float = 0.02  # control cycle: feedback read and E-stop check at least this often
    telemetry_every: int = 10  # read voltage and temperature every N cycles
    retries: int = 4  # attempts per transaction ...
    retry_window_s: float = 0.25  # ... within this wall-clock window
    return_delay_us: int | None = None  # write this return delay time at connect (None: leave it)
    latency_timer_ms: float = 16.0  # USB adapter latency; status timeout = 2x this + 2 ms + bytes (SDK rule)

    def __post_init__(self) -> None:
        ids = [j.id for j in self.joints]
        if len(set(ids)) != len(ids):
            raise FileFormatError(f"{self.path}: servo ids must be unique, got {ids}")
        if self.baud not in STANDARD_BAUDS:
            raise FileFormatError(
                f"{self.path}: baud {self.baud} is not a standard rate (expected one of {', '.join(map(str, STANDARD_BAUDS))}; the rexarm bus runs at 1000000)"
            )
        if not 0 <= self.latency_timer_ms <= 255:
            raise FileFormatError(f"{self.path}: latency_timer_ms must be 0..255 ms, got {self.latency_timer_ms:g}")
        if not (0.001 <= self.cycle_s <= 1.0 and self.telemetry_every >= 1 and self.retries >= 1 and self.retry_window_s > 0):
            raise FileFormatError(
                f"{self.path}: cycle_s must be in [0.001, 1] s, telemetry_every >= 1, retries >= 1, retry_window_s > 0"
            )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> JointProfile:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(f"no joint {name!r} in {self.path}; joints: {', '.join(self.names)}")

    def by_id(self, dxl_id: int) -> JointProfile:
        for j in self.joints:
            if j.id == dxl_id:
                return j
        raise KeyError(f"no servo id {dxl_id} in {self.path}")


def model_joint_ranges(xml: Path = ROBOT_XML) -> dict[str, tuple[float, float]]:
    """Actuated joints of the MJCF, in actuator order -> (lower, upper) [rad]."""
    m = mujoco.MjModel.from_xml_path(str(xml))
    out: dict[str, tuple[float, float]] = {}
    for a in range(m.nu):
        j = int(m.actuator_trnid[a, 0])
        out[m.joint(j).name] = (float(m.jnt_range[j, 0]), float(m.jnt_range[j, 1]))
    return out


def _need(d: dict, key: str, types: tuple[type, ...], where: str, path: Path) -> object:
    if key not in d:
        raise FileFormatError(f"{path}: {where}: missing key {key!r}")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, types):
        want = " or ".join(t.__name__ for t in types)
        raise FileFormatError(f"{path}: {where}: {key} must be {want}, got {v!r}")
    return v


def _joint(name: str, d: object, path: Path) -> JointProfile:
    where = f"[joints.{name}]"
    if not isinstance(d, dict):
        raise FileFormatError(f"{path}: {where} must be a table")
    unknown = set(d) - _JOINT_KEYS
    if unknown:
        raise FileFormatError(f"{path}: {where}: unknown keys {sorted(unknown)} (accepted: {', '.join(sorted(_JOINT_KEYS))})")
    model = _need(d, "model", (str,), where, path)
    if model not in SERVO_MODELS:
        raise FileFormatError(f"{path}: {where}: model {model!r} unknown (expected one of {', '.join(SERVO_MODELS)})")
    servo = SERVO_MODELS[model]
    dxl_id = _need(d, "id", (int,), where, path)
    if not 0 <= dxl_id <= 252:
        raise FileFormatError(f"{path}: {where}: id {dxl_id} out of range (expected 0..252)")
    protocol = float(_need(d, "protocol", (int, float), where, path))
    if protocol != servo.protocol:
        raise FileFormatError(f"{path}: {where}: protocol {protocol:g}, but the {model} speaks {servo.protocol:g}")
    direction = _need(d, "direction", (int,), where, path)
    if direction not in (1, -1):
        raise FileFormatError(f"{path}: {where}: direction must be 1 or -1, got {direction}")
    zero = _need(d, "zero_ticks", (int,), where, path)
    if not 0 <= zero < servo.ticks:
        raise FileFormatError(f"{path}: {where}: zero_ticks {zero} outside the {model} encoder (0..{servo.ticks - 1})")
    lo = float(_need(d, "lower_deg", (int, float), where, path))
    hi = float(_need(d, "upper_deg", (int, float), where, path))
    if not lo < hi:
        raise FileFormatError(f"{path}: {where}: lower_deg {lo:g} must be below upper_deg {hi:g}")
    jp = JointProfile(name, model, dxl_id, protocol, direction, zero, math.radians(lo), math.radians(hi))
    u = jp.units
    for deg in (lo, hi):
        # One tick of slack: +180 deg on a 4096-tick encoder centred at 2048 is tick 4096.
        t = zero + direction * round(math.radians(deg) / u.rad_per_tick)
        if not -1 <= t <= u.max_ticks + 1:
            raise FileFormatError(
                f"{path}: {where}: limit {deg:g} deg maps to tick {t}, outside the {model} encoder (0..{u.max_ticks})"
            )
    return jp


def load_profile(path: str | Path = DEFAULT_PROFILE, *, check_model: bool = True) -> HardwareProfile:
    """Parse and validate a hardware profile; with check_model, compare it with the MJCF."""
    path = Path(path)
    if not path.is_file():
        raise FileFormatError(f"hardware profile not found: {path} (expected a TOML file like hw/rexarm.toml)")
    _, text = read_text(path, "hardware profile")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise FileFormatError(f"{path}: {e}") from e
    unknown = set(doc) - _TOP_KEYS
    if unknown:
        raise FileFormatError(f"{path}: unknown keys {sorted(unknown)} (accepted: {', '.join(sorted(_TOP_KEYS))})")
    port = _need(doc, "port", (str,), "top level", path)
    baud = _need(doc, "baud", (int,), "top level", path)
    joints_doc = _need(doc, "joints", (dict,), "top level", path)
    joints = tuple(_joint(n, d, path) for n, d in joints_doc.items())
    opts: dict[str, object] = {}
    for key, types in (("latency_timer_ms", (int, float)), ("cycle_s", (int, float)), ("telemetry_every", (int,)), ("retries", (int,)),
                       ("retry_window_s", (int, float)), ("return_delay_us", (int,))):
        if key in doc:
            opts[key] = _need(doc, key, types, "top level", path)
    if "return_delay_us" in opts and not 0 <= int(opts["return_delay_us"]) <= 508:  # type: ignore[arg-type]
        raise FileFormatError(f"{path}: return_delay_us must be 0..508 (2 us per register unit)")
    prof = HardwareProfile(path, port, baud, joints, **opts)  # type: ignore[arg-type]
    if check_model:
        check_against_model(prof)
    return prof


def check_against_model(prof: HardwareProfile, xml: Path = ROBOT_XML) -> None:
    """Refuse a profile whose joints or limits differ from the MJCF; list every difference."""
    model = model_joint_ranges(xml)
    diffs: list[str] = []
    if list(prof.names) != list(model):
        missing = [n for n in model if n not in prof.names]
        extra = [n for n in prof.names if n not in model]
        if missing:
            diffs.append(f"missing joints {missing}")
        if extra:
            diffs.append(f"joints not in the model {extra}")
        if not missing and not extra:
            diffs.append(f"joint order {list(prof.names)}, model order {list(model)}")
    for j in prof.joints:
        if j.name not in model:
            continue
        mlo, mhi = (math.degrees(v) for v in model[j.name])
        plo, phi = math.degrees(j.lower_rad), math.degrees(j.upper_rad)
        if abs(plo - mlo) > LIMIT_TOL_DEG:
            diffs.append(f"{j.name}: lower limit {plo:g} deg, model says {mlo:g}")
        if abs(phi - mhi) > LIMIT_TOL_DEG:
            diffs.append(f"{j.name}: upper limit {phi:g} deg, model says {mhi:g}")
    if diffs:
        raise FileFormatError(f"{prof.path} does not match {xml.name}: " + "; ".join(diffs))
