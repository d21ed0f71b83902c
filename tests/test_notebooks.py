"""Every notebook in notebooks/ runs top to bottom without an error (nbclient), and
asserts the numbers it shows in a final *Checks* cell."""

import pathlib

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOKS = sorted((pathlib.Path(__file__).parents[1] / "notebooks").glob("*.ipynb"))


def test_the_six_notebooks_are_there():
    assert {p.name for p in NOTEBOOKS} == {
        "cycle_fit.ipynb",
        "paper_figures.ipynb",
        "inverse_fit.ipynb",
        "jkr_cycle.ipynb",
        "rheometer_to_adhesion.ipynb",
        "theories.ipynb",
    }
    for path in NOTEBOOKS:  # each ends by asserting its key numbers
        nb = nbformat.read(path, as_version=4)
        last = [c for c in nb.cells if c.cell_type == "code"][-1]
        assert last.source.count("assert ") >= 3, path.name


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, tmp_path):
    nb = nbformat.read(path, as_version=4)
    # run in a scratch folder: whatever a notebook writes stays out of the repository
    NotebookClient(
        nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(tmp_path)}}
    ).execute()
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])
              if o.get("output_type") == "error"]  # fmt: skip
    assert not errors
    images = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
    assert images, "every notebook shows at least one figure"
