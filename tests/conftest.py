import os

# Headless rendering on CI machines: Mesa's software EGL (osmesa is not installed).
os.environ.setdefault("MUJOCO_GL", "egl")


def pytest_terminal_summary(terminalreporter):
    """How many inputs each fuzz target tried (tests/fuzzing.py), when any fuzz test ran."""
    import sys

    fuzzing = sys.modules.get("fuzzing")
    if fuzzing is not None and fuzzing.TALLIES:
        terminalreporter.section("fuzz inputs tried")
        for line in fuzzing.summary_lines():
            terminalreporter.write_line(line)
