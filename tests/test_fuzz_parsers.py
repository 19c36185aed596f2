"""Every file parser, fuzzed: any input either parses or raises the project's own error with a
one-line message. Inputs start from the shipped files and are mutated twice over: as parsed
documents (a value replaced, a key dropped or added, deep in the tables) and as raw bytes."""

from __future__ import annotations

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
    doc_examples: int = 500  # document mutations per CI run
    byte_examples: int = 400  # byte mutations per CI run


#: One line per parser (the plant and suite parsers join here when they land).
PARSERS = {
    "task": Parser(load_task, tuple(sorted((ROOT / "tasks").glob("*.toml")))),
    "layout": Parser(load_layout, tuple(sorted((ROOT / "examples").glob("*layout.toml"))), 400, 250),
    "waypoints": Parser(load_waypoints, (ROOT / "examples" / "course_waypoints.toml",)),
    "calibration": Parser(load_calibration, (ROOT / "models/rexarm/twin_calibration.toml", ROOT / "hw/calibration/kinect.toml")),
    "profile": Parser(load_profile, (ROOT / "hw" / "rexarm.toml",)),
    "randomization": Parser(load_randomization, (ROOT / "models/rexarm/randomize.toml",), 200, 150),
}


def _keys(doc: Any) -> set[str]:
    if isinstance(doc, dict):
        return set(doc) | set().union(*(_keys(v) for v in doc.values()))
    if isinstance(doc, list):
        return set().union(*(_keys(v) for v in doc)) if doc else set()
    return set()


SCALARS = st.one_of(
    st.integers(), st.integers(-5, 300), st.floats(), st.floats(-1e3, 1e3), st.booleans(),
    st.text(max_size=12), st.sampled_from(["red", "open", "closed", "pnp", "corners", "cubic", "MX-28", "XL-320", ""]),
)
VALUES = st.recursive(SCALARS, lambda inner: st.lists(inner, max_size=6) | st.dictionaries(st.text(max_size=8), inner, max_size=4), max_leaves=12)


@st.composite
def mutated_doc(draw, seed_doc: dict, vocabulary: list[str]) -> dict:
    """The document with 1-4 edits, each at a random depth."""
    import copy

    doc = copy.deepcopy(seed_doc)
    for _ in range(draw(st.integers(1, 4))):
        node: Any = doc
        while True:  # walk down while the draw says so
            children = list(node) if isinstance(node, dict) else list(range(len(node)))
            kids = [c for c in children if isinstance(node[c], (dict, list)) and node[c]]
            if not kids or not draw(st.booleans()):
                break
            node = node[draw(st.sampled_from(kids))]
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        op = draw(st.sampled_from(["replace", "delete", "add"] if keys else ["add"]))
        if op == "add":
            value = draw(VALUES)
            if isinstance(node, dict):
                node[draw(st.sampled_from(vocabulary) | st.text(min_size=1, max_size=8))] = value
            else:
                node.insert(draw(st.integers(0, len(node))), value)
        else:
            k = draw(st.sampled_from(keys))
            if op == "delete":
                del node[k]
            else:
                node[k] = draw(VALUES | st.sampled_from([[], {}, [[]], node[k]]))
    return doc


TOKENS = [b"[", b"]", b"[[", b"]]", b"=", b'"', b"'", b"\n", b"#", b",", b".", b"-", b"nan", b"inf", b"-1e400",
          b"1e308", b"99999999999999999999", b"\x00", b"\xff", b"\xfe\xff", b"\t", b"[block]", b"[[waypoint]]",
          b"{", b"}", b"true", b"0x10", b"1979-05-27T07:32:00Z"]


@st.composite
def mutated_bytes(draw, text: bytes) -> bytes:
    """1-6 byte-level edits: insert a token or random bytes, delete a run, duplicate a line."""
    b = bytearray(text)
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(b)))
        op = draw(st.sampled_from(["token", "bytes", "delete", "line"]))
        if op == "token":
            b[i:i] = draw(st.sampled_from(TOKENS))
        elif op == "bytes":
            b[i:i] = draw(st.binary(min_size=1, max_size=8))
        elif op == "delete":
            del b[i : i + draw(st.integers(1, 40))]
        else:
            lines = bytes(b).split(b"\n")
            j = draw(st.integers(0, len(lines) - 1))
            lines.insert(draw(st.integers(0, len(lines))), lines[j])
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


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_any_document_parses_or_is_one_line_of_the_projects_error(name, workdir):
    p = PARSERS[name]
    docs = [tomllib.loads(s.read_text()) for s in p.seeds]
    vocabulary = sorted(set().union(*(_keys(d) for d in docs)))
    target = workdir / f"{name}.toml"

    @examples(p.doc_examples)
    @given(data=st.data())
    def run(data):
        doc = data.draw(mutated_doc(docs[data.draw(st.integers(0, len(docs) - 1))], vocabulary))
        try:
            text = tomli_w.dumps(doc)
        except (TypeError, ValueError):  # not representable in TOML (e.g. a nested empty key)
            return
        target.write_text(text)
        check(f"{name} (documents)", p.load, target)

    run()


@pytest.mark.parametrize("name", sorted(PARSERS))
def test_any_bytes_parse_or_are_one_line_of_the_projects_error(name, workdir):
    p = PARSERS[name]
    texts = [s.read_bytes() for s in p.seeds]
    target = workdir / f"{name}.bytes.toml"

    @examples(p.byte_examples)
    @given(data=st.data())
    def run(data):
        target.write_bytes(data.draw(mutated_bytes(texts[data.draw(st.integers(0, len(texts) - 1))])))
        check(f"{name} (bytes)", p.load, target)

    run()


def test_the_seed_files_parse():
    for p in PARSERS.values():
        for s in p.seeds:
            p.load(s)
