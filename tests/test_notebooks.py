"""The notebooks in notebooks/ run top to bottom in a fresh kernel (nbclient), and are stored
without outputs. Each notebook asserts what it shows (e.g. eight IK branches, the seed's
15 mm localisation bound), so a notebook that runs but draws nonsense fails here too."""

from __future__ import annotations

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))
_CELL_TIMEOUT_S = 300  # a generous bound for a loaded 2-core machine; not a speed check


def test_the_four_topics_are_there():
    names = [p.stem for p in NOTEBOOKS]
    for topic in ("kinematics", "calibration", "detection", "rehearse"):
        assert any(topic in n for n in names), (topic, names)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_stored_without_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, f"{path.name}: strip outputs before committing"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.stem for p in NOTEBOOKS])
def test_runs_top_to_bottom(path, monkeypatch):
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the kernel's inline backend: PNGs, no display
    nb = nbformat.read(path, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=_CELL_TIMEOUT_S, kernel_name="python3",
                                     resources={"metadata": {"path": str(path.parent)}})
    client.execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if o.output_type == "error"]
    assert not errors
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs if "image/png" in o.get("data", {})]
    assert images, f"{path.name} drew no figure"
