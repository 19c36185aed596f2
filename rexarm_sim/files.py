"""Reading the project's TOML files (waypoints, layouts, tasks, calibration, picks, hardware
profile) with one kind of error: FILE: what went wrong."""

from __future__ import annotations

import codecs
import tomllib
from pathlib import Path
from typing import Any

from .errors import FileFormatError

__all__ = ["read_text", "read_toml"]

# Byte-order marks an editor writes when it saves as UTF-16/32 ("Unicode" in Windows Notepad).
_BOMS = ((codecs.BOM_UTF32_LE, "UTF-32"), (codecs.BOM_UTF32_BE, "UTF-32"),
         (codecs.BOM_UTF16_LE, "UTF-16"), (codecs.BOM_UTF16_BE, "UTF-16"))


def read_text(path: str | Path, kind: str) -> tuple[Path, str]:
    """(path, text) of a UTF-8 text file; FileFormatError naming the file when it cannot be
    read or is not UTF-8 text (UTF-16 from an editor, a binary file). A UTF-8 BOM is dropped."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as e:
        raise FileFormatError(f"{path}: cannot read {kind} file ({e.strerror or e})") from e
    for bom, name in _BOMS:
        if data.startswith(bom):
            raise FileFormatError(f"{path}: {kind} file is {name} text (accepted: UTF-8; save it as UTF-8)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FileFormatError(
            f"{path}: {kind} file is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start}; "
            "accepted: a UTF-8 TOML file)"
        ) from e
    if "\x00" in text:
        raise FileFormatError(f"{path}: {kind} file is binary (NUL byte at offset {text.index(chr(0))}; accepted: a UTF-8 TOML file)")
    return path, text


def read_toml(path: str | Path, kind: str) -> tuple[Path, str, dict[str, Any]]:
    """(path, text, parsed document) of a TOML file; FileFormatError naming the file and the
    problem when it cannot be read or parsed. ``kind`` names the file in messages ("layout")."""
    path, text = read_text(path, kind)
    try:
        return path, text, tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise FileFormatError(f"{path}: not valid TOML: {e}") from e
