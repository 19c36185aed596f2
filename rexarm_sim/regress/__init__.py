"""Regression of competition tasks: suites of runs (task x seed x controller x backend), run
in worker processes or on Ray, reported as a table, JSON, JUnit XML and markdown, and compared
with a baseline."""

from .suite import RunSpec, Suite, load_suite

__all__ = ["RunSpec", "Suite", "load_suite"]
