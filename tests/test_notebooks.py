"""Every notebook in notebooks/ runs top to bottom without an error.

Each notebook is read into memory and executed there with nbclient (the ``python3``
kernel that ipykernel provides in this environment, the working directory the repository
root), so the committed file never receives outputs. Nothing is installed.
"""

import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

REPO_ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((REPO_ROOT / "notebooks").glob("*.ipynb"))
# 03_results draws a reproduction's results: tests/test_reproduce.py runs it on the --quick output;
# 04_training_run a training workdir: run here on a tiny one.
RUN_HERE = [p for p in NOTEBOOKS if p.name not in ("03_results.ipynb", "04_training_run.ipynb")]
# nbclient's timeout is per cell: it stops a hung cell; the total is checked after the run.
TIMEOUT_S = 300


def test_there_are_notebooks():
    assert NOTEBOOKS, f"no notebooks found in {REPO_ROOT / 'notebooks'}"


def execute(path):
    """Run a notebook in memory (the committed file untouched); its outputs, after checks."""
    committed = path.read_bytes()
    nb = nbformat.reads(committed.decode("utf-8"), as_version=4)
    client = NotebookClient(
        nb,
        timeout=TIMEOUT_S,
        kernel_name="python3",
        resources={"metadata": {"path": str(REPO_ROOT)}},
    )
    start = time.perf_counter()
    client.execute()  # raises CellExecutionError with the cell and its traceback
    elapsed = time.perf_counter() - start
    assert elapsed < TIMEOUT_S, f"{path.name} took {elapsed:.0f} s"
    errors = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", []) if o.output_type == "error"]
    assert not errors
    assert path.read_bytes() == committed  # executed in memory only
    return [o for cell in nb.cells if cell.cell_type == "code" for o in cell.get("outputs", [])]


@pytest.mark.parametrize("path", RUN_HERE, ids=[p.name for p in RUN_HERE])
def test_notebook_runs(path):
    execute(path)


@pytest.mark.slow
def test_the_training_run_notebook_takes_any_workdir(tmp_path, monkeypatch):
    from experiments import train

    work = tmp_path / "a run anywhere"
    assert train.main(["--agent", "qlearning", "--episodes", "2", "--seeds", "1", "--eval-episodes", "1",
                       "--workdir", str(work), "--no-progress"]) == 0
    monkeypatch.setenv("ACTIVESLAM_WORKDIR", str(work))
    outputs = execute(REPO_ROOT / "notebooks" / "04_training_run.ipynb")
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert str(work) in text and "qlearning in env1" in text
    assert "decisions (" in text and "resamplings" in text
    assert sum("image/png" in o.get("data", {}) for o in outputs) >= 3  # curves, chunks, the episode


@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_committed_notebook_has_no_outputs(path):
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None, f"{path.name}: clear the outputs before committing"
