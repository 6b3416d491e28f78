"""The example notebook executes from a clean kernel (so it cannot rot)."""

from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "inspect_reaction_forces.ipynb"


def test_notebook_is_stored_without_outputs():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def execute_notebook(cwd: Path):
    """Run the notebook in a fresh kernel started in ``cwd``; return it with its outputs.

    The kernel is the ``python3`` kernel of the running interpreter, so it sees the
    installed package; starting it outside ``notebooks/`` checks that the notebook
    needs no path relative to the checkout (it reads its log through the datasets API).
    """
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(cwd)}})
    client.execute()  # raises CellExecutionError with the failing cell's traceback
    return nb


def check_outputs(nb) -> None:
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert [o for o in outputs if o.output_type == "error"] == []
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 4  # normal forces, ZMP, flagged transients, margin
    # The last cell lists the files of the report it wrote into a temporary folder.
    last = "".join(o.get("data", {}).get("text/plain", "") for o in nb.cells[-1].outputs)
    for name in ("report.html", "summary.json", "timeseries.csv", "margin.png"):
        assert name in last, last


def test_notebook_executes(tmp_path):
    check_outputs(execute_notebook(tmp_path))
