"""Randomised plants: ranges over the plant model's keys, and the plant a seed draws from them.

A randomisation file (``models/rexarm/randomize.toml`` is the default) has the plant file's
tables, each key a table of ``low``, ``high`` and ``reason``; ``joints.all`` stands for every
joint that models the key. A SPEC on the command line is ``[BASE][,KEY=LO:HI|KEY=V]...``: BASE
is ``default``, ``none`` (no ranges) or a randomisation file, and each override replaces one
key's range (``V``: a fixed value). A draw is a pure function of (ranges, seed): each key has
its own random stream, so changing one key's range leaves every other key's draw as it was.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import FileFormatError
from .files import read_toml
from .plant import UNMODELLED, Plant
from .rehearsal.tomlcheck import Where
from .robot import JOINTS

__all__ = ["Range", "Randomization", "DEFAULT_RANDOMIZE_TOML", "DRAW_STREAM", "DRAW_DECIMALS",
           "load_randomization", "parse_spec", "plant_key_value"]

DEFAULT_RANDOMIZE_TOML = Path(__file__).resolve().parent.parent / "models" / "rexarm" / "randomize.toml"
#: The first word of every draw's seed sequence ("rand"): keeps the plant's streams apart from
#: the layout's and the camera noise's, which are seeded by the run's seed alone.
DRAW_STREAM = 0x72616E64
#: Drawn values are rounded to this many decimals, so a plant file of them reads back exactly
#: and a run's reason stays readable.
DRAW_DECIMALS = 4
ALL_JOINTS = "all"


@dataclass(frozen=True)
class Range:
    """One plant key drawn uniformly in [low, high] (each component, for a vector key)."""

    key: str  # "blocks.friction", "joints.base.offset_deg"
    low: float
    high: float
    reason: str = ""

    @property
    def fixed(self) -> bool:
        return self.low == self.high


def _nominal_dict() -> dict[str, Any]:
    return Plant.nominal().to_dict()


def plant_key_value(key: str) -> Any:
    """The nominal value of a plant key path, or FileFormatError listing the accepted keys."""
    doc = _nominal_dict()
    parts = key.split(".")
    node: Any = doc
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            if i == 1 and parts[0] == "joints":
                accepted = ", ".join([*JOINTS, ALL_JOINTS])
            elif isinstance(node, dict):
                accepted = ", ".join(sorted(node))
            else:
                accepted = "a plant key such as blocks.friction"
            raise FileFormatError(f"unknown plant key {key!r}: no {part!r} (accepted: {accepted})")
        node = node[part]
    if isinstance(node, dict):
        raise FileFormatError(f"{key!r} is a table of the plant, not a key (its keys: {', '.join(node)})")
    return node


def _expand(key: str) -> list[str]:
    """A key path with joints.all replaced by every joint that models the key."""
    parts = key.split(".")
    if len(parts) == 3 and parts[0] == "joints" and parts[1] == ALL_JOINTS:
        keys = [f"joints.{j}.{parts[2]}" for j in JOINTS if (j, parts[2]) not in UNMODELLED]
        plant_key_value(keys[0])
        return keys
    plant_key_value(key)
    return [key]


def _set(doc: dict[str, Any], key: str, value: object) -> None:
    *tables, name = key.split(".")
    for t in tables:
        doc = doc.setdefault(t, {})
    doc[name] = value


class Randomization:
    """Ranges by plant key path (joints.all expanded), and the plants seeds draw from them."""

    def __init__(self, ranges: Mapping[str, Range] | None = None, name: str = "none") -> None:
        self.ranges: dict[str, Range] = dict(ranges or {})
        self.name = name

    def with_range(self, key: str, low: float, high: float, reason: str, where: str) -> Randomization:
        """This randomisation with one key's range (joints.all: every joint's) replaced."""
        out = Randomization(self.ranges, self.name)
        try:
            keys = _expand(key)
        except FileFormatError as e:
            raise FileFormatError(f"{where}: {e}") from None
        for k in keys:
            _check_range(k, low, high, where)
            out.ranges[k] = Range(k, float(low), float(high), reason)
        return out

    def values(self, seed: int) -> dict[str, Any]:
        """The drawn value of every key, by key path (a list for a vector key)."""
        out: dict[str, Any] = {}
        for key, r in self.ranges.items():
            nominal = plant_key_value(key)
            n = len(nominal) if isinstance(nominal, list) else 1
            rng = np.random.default_rng([DRAW_STREAM, seed, zlib.crc32(key.encode())])
            u = rng.random(n)
            v = [min(max(round(r.low + x * (r.high - r.low), DRAW_DECIMALS), r.low), r.high) for x in u]
            out[key] = v if isinstance(nominal, list) else v[0]
        return out

    def draw(self, seed: int, base: Plant | None = None) -> Plant:
        """The plant of ``seed``: ``base`` (default nominal) with every range's key drawn."""
        doc: dict[str, Any] = {}
        for key, v in self.values(seed).items():
            _set(doc, key, v)
        return (base or Plant.nominal()).with_values(doc, source=f"{self.name} draw of seed {seed}")

    def describe(self, seed: int) -> str:
        """The draw in one line: the drawn keys, joints as one value per joint (JOINTS order)."""
        values = self.values(seed)
        fmt = lambda v: "/".join(f"{x:.3g}" for x in v) if isinstance(v, list) else f"{v:.3g}"  # noqa: E731
        joints: dict[str, list[str]] = {}
        tables: dict[str, list[str]] = {}
        for key, v in values.items():
            parts = key.split(".")
            if parts[0] == "joints":
                joints.setdefault(parts[2], ["-"] * len(JOINTS))[JOINTS.index(parts[1])] = fmt(v)
            else:
                tables.setdefault(parts[0], []).append(f"{parts[1]}={fmt(v)}")
        items = [f"joints {' '.join(f'{k}=' + '/'.join(v) for k, v in joints.items())}"] if joints else []
        items += [f"{t} {' '.join(kv)}" for t, kv in tables.items()]
        return f"plant {self.name} seed {seed}: " + "; ".join(items) if items else f"plant {self.name}: no ranges"


def _check_range(key: str, low: object, high: object, where: str) -> None:
    for name, v in (("low", low), ("high", high)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise FileFormatError(f"{where}: {key} {name} must be a number, got {v!r}")
    if low > high:  # type: ignore[operator]
        raise FileFormatError(f"{where}: {key} low {low:g} is above high {high:g} (accepted: low <= high)")
    nominal = plant_key_value(key)
    for v in (low, high):  # the plant's own checks: both ends must be plants it accepts
        doc: dict[str, Any] = {}
        _set(doc, key, [v] * len(nominal) if isinstance(nominal, list) else v)
        try:
            Plant.nominal().with_values(doc, source="x")
        except FileFormatError as e:
            raise FileFormatError(f"{where}: range of {str(e).removeprefix('x: ')}") from None


def load_randomization(path: str | Path) -> Randomization:
    """A randomisation file: the plant file's tables, each key a table {low, high, reason}."""
    path, text, doc = read_toml(path, "randomization")
    where = Where(path, text)
    name = "default" if Path(path).resolve() == DEFAULT_RANDOMIZE_TOML else str(path)
    out = Randomization(name=name)

    def walk(node: Mapping[str, Any], prefix: str) -> None:
        nonlocal out
        for k, v in node.items():
            key = f"{prefix}.{k}" if prefix else k
            if not prefix and k == "description":
                continue
            if not isinstance(v, Mapping):
                raise FileFormatError(f"{where(prefix, k)}: {key} must be a table of low, high and reason "
                                      f"(e.g. [{key}] low = 0.5, high = 0.7, reason = \"...\"), got {v!r}")
            if "low" not in v and "high" not in v and "reason" not in v:
                walk(v, key)
                continue
            loc = where(key)
            missing = [m for m in ("low", "high", "reason") if m not in v]
            unknown = sorted(set(v) - {"low", "high", "reason"})
            if missing or unknown:
                what = f"lacks {missing[0]!r}" if missing else f"has unknown key {unknown[0]!r}"
                raise FileFormatError(f"{loc}: [{key}] {what} (accepted: low, high, reason; each range gives all three)")
            if not isinstance(v["reason"], str) or not v["reason"].strip():
                raise FileFormatError(f"{loc}: [{key}] reason must say why the range is what it is, got {v['reason']!r}")
            out = out.with_range(key, v["low"], v["high"], v["reason"], loc)

    walk(doc, "")
    return out


def _number(text: str, item: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise FileFormatError(f"--randomize item {item!r}: {text!r} is not a number "
                              "(accepted: KEY=LO:HI or KEY=VALUE, e.g. blocks.friction=0.4:0.7)") from None
    return v


def parse_spec(spec: str, base_dir: Path | None = None) -> Randomization:
    """A SPEC: ``[default|none|FILE][,KEY=LO:HI|KEY=V]...`` (no BASE: default); FILE relative
    to ``base_dir`` (default the working directory)."""
    items = [s.strip() for s in spec.split(",")]
    if not spec.strip() or any(not s for s in items):
        raise FileFormatError(f"--randomize {spec!r}: an empty item (accepted: default, none, a file, "
                              "then KEY=LO:HI or KEY=VALUE items, comma-separated)")
    head = items[0] if "=" not in items[0] else "default"
    rest = items[1:] if "=" not in items[0] else items
    if head == "none":
        out = Randomization(name="none")
    elif head == "default":
        out = load_randomization(DEFAULT_RANDOMIZE_TOML)
    else:
        path = Path(head) if Path(head).is_absolute() or base_dir is None else base_dir / head
        if not path.is_file():
            raise FileFormatError(f"--randomize {head!r}: no such randomization file (accepted: default, none, "
                                  "a randomization file, or KEY=LO:HI items)")
        out = load_randomization(path)
    for item in rest:
        key, sep, value = item.partition("=")
        if not sep:
            raise FileFormatError(f"--randomize item {item!r}: expected KEY=LO:HI or KEY=VALUE "
                                  "(only the first item may name default, none or a file)")
        lo_text, colon, hi_text = value.partition(":")
        low = _number(lo_text, item)
        high = _number(hi_text, item) if colon else low
        out = out.with_range(key.strip(), low, high, "--randomize", f"--randomize item {item!r}")
    if rest:
        out.name = spec
    return out
