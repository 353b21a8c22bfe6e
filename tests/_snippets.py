"""Running the Python blocks of a Markdown page as a reader would paste them (shared by
tests/test_snippets.py, the README, and tests/test_snippets_docs.py, the documentation pages:
two files, so that the two xdist workers run them side by side).

The blocks of one page run in order, in one namespace, in a fresh folder (files the examples
write land there). A block that cannot run here says why in an HTML comment on the line before
it, ``<!-- not run: <reason> -->`` (e.g. it needs a Slurm cluster)."""

import os
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC_PAGES = sorted((ROOT / "docs").rglob("*.md"))
_BLOCK = re.compile(r"(?P<before>[^\n]*)\n```python\n(?P<code>.*?)\n```", re.S)
_SKIP = re.compile(r"<!--\s*not run:\s*(?P<why>[^>]*?)\s*-->")


def blocks(path: Path):
    """``(line, code, skip reason or None)`` of every ```python block of `path`."""
    text = "\n" + path.read_text()
    out = []
    for m in _BLOCK.finditer(text):
        line = text[: m.start("code")].count("\n")
        skip = _SKIP.search(m.group("before"))
        out.append((line, m.group("code"), skip.group("why") if skip else None))
    return out


def run_page(page: Path, folder: Path, monkeypatch) -> int:
    """Run the blocks of `page` in `folder`; return how many ran. A failing block raises an
    AssertionError naming the page and line."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    monkeypatch.chdir(folder)
    monkeypatch.setenv("BEARINGJAX_NO_PROGRESS", "1")
    namespace = {"__name__": f"snippets:{page.name}"}
    ran = 0
    for line, code, why in blocks(page):
        if why is not None:
            continue
        try:
            exec(compile(code, f"{page}:{line}", "exec"), namespace)
        except Exception as e:  # noqa: BLE001 - name the block that failed
            raise AssertionError(f"{page.relative_to(ROOT)} block at line {line} failed: {e!r}")
        ran += 1
    plt.close("all")
    assert os.getcwd() == str(folder)
    return ran
