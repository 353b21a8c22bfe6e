"""Every Python block of the documentation pages runs (tests/_snippets.py says how). Slow."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from _snippets import DOC_PAGES, ROOT, blocks, run_page  # noqa: E402


@pytest.mark.slow
@pytest.mark.parametrize("page", DOC_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_page_snippets_run(page, tmp_path, monkeypatch):
    assert run_page(page, tmp_path, monkeypatch) == sum(why is None for _, _, why in blocks(page))
