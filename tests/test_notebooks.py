"""Execute every notebook in ``notebooks/`` and check that it runs cleanly.

Each notebook is copied to a temporary directory and executed there with ``nbclient`` (the
committed notebook, with its saved outputs, is never touched). ``BEARINGJAX_NOTEBOOK_FAST=1`` is
set in the kernel's environment; notebooks may read it to use fewer points.
"""

import re
import shutil
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")

NOTEBOOK_DIR = Path(__file__).resolve().parent.parent / "notebooks"
NOTEBOOKS = sorted(NOTEBOOK_DIR.glob("*.ipynb"))


def test_notebooks_found():
    assert NOTEBOOKS, f"no notebooks in {NOTEBOOK_DIR}"


@pytest.mark.slow
@pytest.mark.parametrize("path", NOTEBOOKS, ids=[p.name for p in NOTEBOOKS])
def test_notebook_executes(path, tmp_path, monkeypatch):
    work = tmp_path / path.name
    shutil.copy(path, work)
    nb = nbformat.read(work, as_version=4)
    committed = key_numbers(nb)
    for cell in nb.cells:  # start from a clean notebook so that stale outputs cannot pass
        if cell.cell_type == "code":
            cell.outputs = []
            cell.execution_count = None

    # The kernel is a subprocess and inherits this environment. jupyter_client replaces the
    # kernelspec's "python" with sys.executable, so the kernel runs in this interpreter.
    monkeypatch.setenv("BEARINGJAX_NOTEBOOK_FAST", "1")
    monkeypatch.setenv("MPLBACKEND", "module://matplotlib_inline.backend_inline")
    client = nbclient.NotebookClient(
        nb,
        timeout=600,
        kernel_name="python3",
        record_timing=False,
        resources={"metadata": {"path": str(tmp_path)}},
    )
    client.execute()  # raises CellExecutionError on the first failing cell
    nbformat.write(nb, work)  # the executed copy, for inspection on failure

    code_cells = [c for c in nb.cells if c.cell_type == "code"]
    assert code_cells, f"{path.name} has no code cells"
    for i, cell in enumerate(code_cells):
        assert cell.outputs, f"{path.name}: code cell {i} produced no output:\n{cell.source}"
        for out in cell.outputs:
            assert out.output_type != "error", f"{path.name}: code cell {i} raised {out.ename}"
            if out.output_type == "stream" and out.name == "stderr":
                assert "Traceback" not in out.text, f"{path.name}: code cell {i}:\n{out.text}"
    # The committed notebook's key numbers are what the code produces now.
    fresh = key_numbers(nb)
    assert committed, f"{path.name}: the committed notebook prints no 'KEY name = value' line"
    assert set(committed) == set(fresh), (sorted(committed), sorted(fresh))
    for name, value in committed.items():
        # Printed with 6 significant digits ("{:.6g}"): agree to the last one.
        assert abs(fresh[name] - value) <= 1e-5 * abs(value) + 1e-300, (
            f"{path.name}: {name} = {fresh[name]!r} now, {value!r} in the committed notebook; "
            "re-execute the notebook"
        )


KEY = re.compile(r"^KEY (\S+) = (\S+)", re.M)


def key_numbers(nb) -> dict:
    """``{name: value}`` of the lines ``KEY name = value`` a notebook printed (numbers that do
    not depend on BEARINGJAX_NOTEBOOK_FAST)."""
    out = {}
    for cell in nb.cells:
        for o in cell.get("outputs", []) if cell.cell_type == "code" else []:
            if o.get("output_type") == "stream":
                out.update({k: float(v) for k, v in KEY.findall(o.get("text", ""))})
    return out
