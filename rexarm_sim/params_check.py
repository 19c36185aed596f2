"""Checks a controller's parameter dataclass runs on itself (__post_init__): the fields named
must be positive numbers, or whole counts of at least one; a ValueError names the field."""

from __future__ import annotations

__all__ = ["require_counts", "require_positive"]


def require_positive(params: object, *names: str) -> None:
    """Each named field of params is a number > 0."""
    for name in names:
        v = getattr(params, name)
        if not v > 0:
            raise ValueError(f"{type(params).__name__}.{name} must be > 0, got {v!r}")


def require_counts(params: object, *names: str) -> None:
    """Each named field of params is an integer >= 1."""
    for name in names:
        v = getattr(params, name)
        if not (isinstance(v, int) and v >= 1):
            raise ValueError(f"{type(params).__name__}.{name} must be an integer >= 1, got {v!r}")
