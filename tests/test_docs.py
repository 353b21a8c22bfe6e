"""The documentation site lists every public name (docs/api/*.md); `mkdocs build --strict`
(.ci/run) checks that every listed and cross-referenced name exists."""

import re
from pathlib import Path

import bearingjax
import bearingjax.internal

DOCS = Path(__file__).resolve().parent.parent / "docs"


def _exported(module):
    """Names a package module hands on with `from ... import x as x` (the public API)."""
    text = Path(module.__file__).read_text()
    return {
        m.group(1)
        for m in re.finditer(r"^from \S+ import \w+ as (\w+)$", text, re.M)
        if not m.group(1).startswith("_")
    }


def test_api_listing_names_every_public_name():
    text = (DOCS / "api" / "bearingjax.md").read_text()
    listed = set(re.findall(r"^\| \[`bearingjax\.(\w+)`\]", text, re.M))  # the table rows
    missing = sorted(_exported(bearingjax) - listed)
    assert not missing, f"add to docs/api/bearingjax.md: {missing}"
    stale = sorted(listed - _exported(bearingjax))
    assert not stale, f"no longer in bearingjax, remove from docs/api/bearingjax.md: {stale}"


def test_internal_page_renders_every_internal_name():
    text = (DOCS / "api" / "internal.md").read_text()
    rendered = set(re.findall(r"^::: bearingjax\.internal\.(\w+)$", text, re.M))
    missing = sorted(_exported(bearingjax.internal) - rendered)
    assert not missing, f"add to docs/api/internal.md: {missing}"


def test_pages_render_public_paths_only():
    for page in DOCS.rglob("*.md"):
        for target in re.findall(r"^::: (\S+)", page.read_text(), re.M):
            assert not any(part.startswith("_") for part in target.split(".")), (page, target)


def test_notebooks_link():
    link = DOCS / "notebooks"
    assert link.is_dir() and sorted(p.name for p in link.glob("*.ipynb")), link
