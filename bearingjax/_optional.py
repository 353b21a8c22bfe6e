"""Optional dependencies, imported at the edge: one helper for every optional import (Dask,
ROSS, pyuff, npTDMS, tqdm, pandas, pyarrow, BlackJAX).

:func:`optional_import` imports a module the first time with its import chatter kept out of the
user's output (ROSS's dependency CoolProp prints its REFPROP search from C to the process's
standard output, and ccp warns about it) and, where the module is missing, raises an
``ImportError`` naming the extra of bearingjax that installs it.
"""

from __future__ import annotations

import contextlib
import importlib
import io
import os
import sys
import tempfile
import warnings

# module -> (the package on PyPI, bearingjax's extra that installs it)
EXTRAS = {
    "ross": ("ross-rotordynamics", "ross"),
    "dask": ("dask[distributed]", "parallel"),
    "pyuff": ("pyuff", "files"),
    "nptdms": ("npTDMS", "files"),
    "tqdm": ("tqdm", "progress"),
    "blackjax": ("blackjax", "posterior"),
    "pandas": ("pandas", "tables"),
    "pyarrow": ("pyarrow", "tables"),
}


def optional_import(name: str, what: str):
    """Import module `name` (e.g. ``"dask.distributed"``) for `what` (e.g. ``"the ROSS
    export"``), silently: during a first import the process's standard output and error (file
    descriptors 1 and 2, so C libraries' prints too) go to a discarded temporary file and
    warnings are ignored. Later imports return the loaded module.

    **Raises:** ``ImportError`` naming the package and the extra, ``pip install
    'bearingjax[extra]'``, where the module (or one it needs) is missing.
    """
    if sys.modules.get(name) is not None:
        return sys.modules[name]
    try:
        with quiet():
            return importlib.import_module(name)
    except ImportError as e:
        package, extra = EXTRAS.get(name.partition(".")[0], (name, None))
        hint = f"pip install 'bearingjax[{extra}]'" if extra else f"pip install {package}"
        raise ImportError(f"{what} needs {package} ({e}): {hint}") from e


def available(name: str) -> bool:
    """Whether the optional module `name` can be imported (found, not imported)."""
    if sys.modules.get(name) is not None:
        return True
    import importlib.util

    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


@contextlib.contextmanager
def quiet():
    """Discard everything written to standard output and error, by Python or by C code, and
    ignore warnings, inside the block (the file descriptors are restored after it)."""
    for s in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            s.flush()
    with (
        contextlib.redirect_stdout(io.StringIO()),
        contextlib.redirect_stderr(io.StringIO()),
        warnings.catch_warnings(),
        _quiet_descriptors(),
    ):
        warnings.simplefilter("ignore")
        yield


@contextlib.contextmanager
def _quiet_descriptors():
    try:
        saved = [os.dup(1), os.dup(2)]
    except OSError:  # no descriptors 1 and 2 (e.g. a Windows GUI process): Python level only
        yield
        return
    sink = tempfile.TemporaryFile()
    try:
        os.dup2(sink.fileno(), 1)
        os.dup2(sink.fileno(), 2)
        yield
    finally:
        _flush_c_streams()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in saved:
            os.close(fd)
        sink.close()


def _flush_c_streams():
    """Flush C's stdio buffers, so that text printed inside the block is written to the sink
    before the descriptors are restored (a pipe or file buffers C's ``printf``)."""
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except Exception:  # no C library by that name (Windows): nothing buffered we can reach
        pass
