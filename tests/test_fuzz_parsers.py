"""Every file parser, fuzzed: any input either parses or raises the project's own error with a
one-line message. Inputs start from the shipped files and are mutated twice over: as parsed
documents (a value replaced, a key dropped or added, deep in the tables) and as raw bytes.

One mutation code takes its choices from a ``pick(n)``: hypothesis's draws for the first SHRUNK
inputs of each kind (a failure shrinks), a seeded Random for the bulk (hypothesis draws the seed;
a draw through hypothesis costs ~10x the parse, so thousands per parser fit only this way)."""

from __future__ import annotations

import random
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from fuzzing import examples, tally
from hypothesis import given
from hypothesis import strategies as st

from rexarm_sim.dynamixel.profile import load_profile
from rexarm_sim.errors import RexarmError
from rexarm_sim.layout import load_layout
from rexarm_sim.perception import load_calibration
from rexarm_sim.randomize import load_randomization
from rexarm_sim.rehearsal.spec import load_task
from rexarm_sim.waypoints import load_waypoints

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Parser:
    load: Callable[[Path], Any]
    seeds: tuple[Path, ...]  # valid files the mutations start from
    inputs: int = 1100  # inputs of each kind (documents, bytes) per CI run


#: Inputs per kind from hypothesis's own choices; the rest come BATCH to a seeded Random.
SHRUNK = 100
BATCH = 25

#: One line per parser (the plant and suite parsers join here when they land).
PARSERS = {
    "task": Parser(load_task, tuple(sorted((ROOT / "tasks").glob("*.toml")))),
    "layout": Parser(load_layout, tuple(sorted((ROOT / "examples").glob("*layout.toml")))),
    "waypoints": Parser(load_waypoints, (ROOT / "examples" / "course_waypoints.toml",)),
    "calibration": Parser(load_calibration, (ROOT / "models/rexarm/twin_calibration.toml", ROOT / "hw/calibration/kinect.toml")),
    "profile": Parser(load_profile, (ROOT / "hw" / "rexarm.toml",)),
    "randomization": Parser(load_randomization, (ROOT / "models/rexarm/randomize.toml",)),
}


def _keys(doc: Any) -> set[str]:
    if isinstance(doc, dict):
        return set(doc) | set().union(*(_keys(v) for v in doc.values()))
    if isinstance(doc, list):
        return set().union(*(_keys(v) for v in doc)) if doc else set()
    return set()


#: A choice among n: hypothesis's (shrinkable) or a seeded Random's (cheap, for the bulk).
Pick = Callable[[int], int]

SCALARS: list[Any] = [
    0, 1, -1, 7, 300, -5, 2**31, 2**63, -(2**63) - 1, 10**30, 0.0, -0.0, 0.5, -1e3, 1e308, 5e-324,
    float("nan"), float("inf"), float("-inf"), True, False, "", "red", "open", "closed", "pnp",
    "corners", "cubic", "MX-28", "XL-320", "\u00e9\u4e2d", "a\nb", " ", "0x10", "1e9", "\x7f",
]
NEW_KEYS = ["x", "", " ", "\u00e9", "a.b", "[", "1", "name", "joints", "z_mm"]


def _value(pick: Pick, depth: int = 0) -> Any:
    """A TOML-ish value: a scalar (most often), a random number, a list or a table of values."""
    kind = pick(8) if depth < 3 else 0
    if kind <= 3:
        return SCALARS[pick(len(SCALARS))]
    if kind == 4:
        return (pick(2001) - 1000) / (1 + pick(100))
    if kind == 5:
        return pick(1 << 20) - (1 << 19)
    if kind == 6:
        return [_value(pick, depth + 1) for _ in range(pick(5))]
    return {NEW_KEYS[pick(len(NEW_KEYS))]: _value(pick, depth + 1) for _ in range(pick(4))}


def mutate_doc(pick: Pick, seed_doc: dict, vocabulary: list[str]) -> dict:
    """The document with 1-4 edits, each at a random depth: a value replaced, a key dropped or added."""
    import copy

    doc = copy.deepcopy(seed_doc)
    for _ in range(1 + pick(4)):
        node: Any = doc
        while True:  # walk down while the draw says so
            children = list(node) if isinstance(node, dict) else list(range(len(node)))
            kids = [c for c in children if isinstance(node[c], (dict, list)) and node[c]]
            if not kids or not pick(2):
                break
            node = node[kids[pick(len(kids))]]
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        op = ("add", "replace", "delete")[pick(3)] if keys else "add"
        if op == "add":
            value = _value(pick)
            if isinstance(node, dict):
                node[vocabulary[pick(len(vocabulary))] if pick(2) else NEW_KEYS[pick(len(NEW_KEYS))]] = value
            else:
                node.insert(pick(len(node) + 1), value)
        elif op == "delete":
            del node[keys[pick(len(keys))]]
        else:
            k = keys[pick(len(keys))]
            choice = pick(5)  # a new value (most often), an empty shape, or itself
            node[k] = _value(pick) if choice < 3 else ([], {}, [[]])[pick(3)] if choice == 3 else node[k]
    return doc


TOKENS = [b"[", b"]", b"[[", b"]]", b"=", b'"', b"'", b"\n", b"#", b",", b".", b"-", b"nan", b"inf", b"-1e400",
          b"1e308", b"99999999999999999999", b"\x00", b"\xff", b"\xfe\xff", b"\t", b"[block]", b"[[waypoint]]",
          b"{", b"}", b"true", b"0x10", b"1979-05-27T07:32:00Z"]


def mutate_bytes(pick: Pick, text: bytes) -> bytes:
    """1-6 byte-level edits: insert a token or random bytes, delete a run, duplicate a line."""
    b = bytearray(text)
    for _ in range(1 + pick(6)):
        i = pick(len(b) + 1)
        op = pick(4)
        if op == 0:
            b[i:i] = TOKENS[pick(len(TOKENS))]
        elif op == 1:
            b[i:i] = bytes(pick(256) for _ in range(1 + pick(8)))
        elif op == 2:
            del b[i : i + 1 + pick(40)]
        else:
            lines = bytes(b).split(b"\n")
            j = pick(len(lines))
            lines.insert(pick(len(lines) + 1), lines[j])
            b = bytearray(b"\n".join(lines))
    return bytes(b)


def check(name: str, load: Callable[[Path], Any], path: Path) -> None:
    """Parses, or raises RexarmError with a one-line message; anything else fails the test."""
    try:
        load(path)
    except RexarmError as e:
        msg = str(e)
        assert msg.strip() and "\n" not in msg and "\r" not in msg, repr(msg)
        tally(name, "refused")
    else:
        tally(name, "parsed")


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("fuzz")


def _inputs(name: str, kind: str):  # noqa: ANN202  (a function: pick -> bytes or None)
    """The generator of one parser's inputs of one kind (documents or bytes), from picks."""
    p = PARSERS[name]
    if kind == "bytes":
        texts = [s.read_bytes() for s in p.seeds]
        return lambda pick: mutate_bytes(pick, texts[pick(len(texts))])
    docs = [tomllib.loads(s.read_text()) for s in p.seeds]
    vocabulary = sorted(set().union(*(_keys(d) for d in docs)))

    def document(pick: Pick) -> bytes | None:
        try:
            return tomli_w.dumps(mutate_doc(pick, docs[pick(len(docs))], vocabulary)).encode()
        except (TypeError, ValueError):  # not representable in TOML (e.g. a nested empty key)
            return None

    return document


@pytest.mark.parametrize("kind", ["documents", "bytes"])
@pytest.mark.parametrize("name", sorted(PARSERS))
def test_any_input_parses_or_is_one_line_of_the_projects_error(name, kind, workdir):
    """SHRUNK inputs from hypothesis's own choices (a failure shrinks to a small edit), then
    the bulk in batches of BATCH from a seeded Random that hypothesis draws (a failure names
    its seed and the input)."""
    make, load = _inputs(name, kind), PARSERS[name].load
    target = workdir / f"{name}.{kind}.toml"
    label = f"{name} ({kind})"

    def one(pick: Pick) -> None:
        data = make(pick)
        if data is None:
            return
        target.write_bytes(data)
        check(label, load, target)

    @examples(SHRUNK)
    @given(data=st.data())
    def shrinkable(data):
        one(lambda n: data.draw(st.integers(0, n - 1)) if n > 1 else 0)

    @examples(max(1, (PARSERS[name].inputs - SHRUNK) // BATCH))
    @given(seed=st.integers(0, 2**64 - 1))
    def bulk(seed):
        rnd = random.Random(seed)
        for _ in range(BATCH):
            try:
                one(rnd.randrange)
            except Exception as e:
                raise AssertionError(f"seed {seed}: {target.read_bytes()[:2000]!r}") from e

    shrinkable()
    bulk()


def test_the_seed_files_parse():
    for p in PARSERS.values():
        for s in p.seeds:
            p.load(s)
