"""Every Python block of the README and of the documentation pages runs, as a reader would
paste them: the blocks of one page in order, in one namespace, in a fresh folder (files the
examples write land there). A block that cannot run here says why in an HTML comment on the
line before it, ``<!-- not run: <reason> -->`` (e.g. it needs a Slurm cluster); the test
checks that the reason is given. Slow: the README alone simulates, identifies and runs a small
Monte Carlo."""

import os
import re
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").rglob("*.md"))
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


def test_blocks_are_found_and_skips_say_why():
    readme = blocks(ROOT / "README.md")
    assert len(readme) >= 4
    for page in PAGES:
        for line, _, why in blocks(page):
            assert why is None or len(why) > 10, f"{page}:{line}: a skipped block says why"


@pytest.mark.slow
@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_snippets_run(page, tmp_path, monkeypatch):
    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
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
    import matplotlib.pyplot as plt

    plt.close("all")
    assert ran or not blocks(page), f"{page}: no block ran"
    assert os.getcwd() == str(tmp_path)
