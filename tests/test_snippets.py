"""Every Python block of the README runs (tests/_snippets.py says how; the documentation pages
are in tests/test_snippets_docs.py). Slow: the README simulates, identifies and runs a small
Monte Carlo."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _snippets import DOC_PAGES, ROOT, blocks, run_page  # noqa: E402


def test_blocks_are_found_and_skips_say_why():
    readme = blocks(ROOT / "README.md")
    assert len(readme) >= 4
    assert DOC_PAGES and sum(len(blocks(p)) for p in DOC_PAGES) >= 10
    for page in [ROOT / "README.md", *DOC_PAGES]:
        for line, _, why in blocks(page):
            assert why is None or len(why) > 10, f"{page}:{line}: a skipped block says why"


@pytest.mark.slow
def test_readme_snippets_run(tmp_path, monkeypatch):
    assert run_page(ROOT / "README.md", tmp_path, monkeypatch) >= 4
