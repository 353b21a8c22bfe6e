"""Optional dependencies (extras) are imported at the edge through one helper: a missing one
names the extra to install (tests/test_ross.py checks that their import chatter stays out of the
user's output)."""

import sys

import pytest


def test_missing_optional_package_names_the_extra(monkeypatch):
    from bearingjax._optional import optional_import

    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    with pytest.raises(ImportError, match=r"pip install 'bearingjax\[tables\]'"):
        optional_import("pyarrow", "writing Parquet files")
