"""Timing, provenance and tables shared by ``experiments/benchmark_*.py``.

As in ``diffrax/benchmarks``: every timed call ends in ``jax.block_until_ready``, the first call
(trace + compile + run) is reported apart from the warm calls, and warm calls are best-of (the
machine may be shared: the load average is recorded before and after).

- :func:`clock`: one call, ``(out, wall s, process-CPU s)``.
- :func:`timed`: the first call and the best of ``repeat`` warm calls, as a :class:`Timing`.
- :func:`provenance` / :func:`finish`: when, where and with what a benchmark ran, for its JSON.
- :func:`header`: the one-line summary of the provenance every benchmark prints first.
- :func:`format_table` / :func:`print_table`: aligned or markdown tables, optionally with a
  ratio column against a baseline row.
"""

import dataclasses
import datetime
import hashlib
import os
import platform
import socket
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path
from typing import Any

import jax

from bearingjax import _config

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("jax", "jaxlib", "diffrax", "equinox", "optimistix", "lineax", "numpy", "scipy")


# ---- timing ----------------------------------------------------------------------------------
def clock(fn, *args):
    """Call ``fn(*args)`` once and wait for it: ``(out, wall s, process-CPU s)``."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = jax.block_until_ready(fn(*args))
    return out, time.perf_counter() - t0, time.process_time() - c0


@dataclasses.dataclass
class Timing:
    """The first call of a function and its warm calls (wall and process-CPU seconds)."""

    out: Any
    first_s: float
    first_cpu_s: float
    warm_s: list[float]
    warm_cpu_s: list[float]

    @property
    def best_s(self) -> float:
        return min(self.warm_s) if self.warm_s else float("nan")

    @property
    def best_cpu_s(self) -> float:
        return min(self.warm_cpu_s) if self.warm_cpu_s else float("nan")

    @property
    def compile_s(self) -> float:
        """First call minus the best warm call: an estimate of trace + compile time."""
        return self.first_s - self.best_s


def timed(fn, *args, repeat: int = 3) -> Timing:
    """``fn(*args)``: the first call (trace + compile + run) apart, then ``repeat`` warm calls.

    Every call ends in ``jax.block_until_ready``; ``.best_s`` is the best warm call."""
    out, first, first_cpu = clock(fn, *args)
    warm, warm_cpu = [], []
    for _ in range(repeat):
        _, w, c = clock(fn, *args)
        warm.append(w)
        warm_cpu.append(c)
    return Timing(out, first, first_cpu, warm, warm_cpu)


def load() -> float:
    """The 1-minute load average, rounded to 0.01."""
    return round(os.getloadavg()[0], 2)


# ---- provenance ------------------------------------------------------------------------------
def _git(*cmd, text=True):
    return subprocess.run(
        ["git", *cmd], cwd=ROOT, capture_output=True, text=text, timeout=10
    ).stdout


def git_state() -> dict:
    """The repository's commit, whether ``bearingjax/`` differs from it (a digest of the diff
    and the untracked files), or ``{"error": ...}`` where git is not available."""
    try:
        diff = _git("diff", "HEAD", "--", "bearingjax", text=False)
        return {
            "commit": _git("rev-parse", "HEAD").strip() or None,
            "bearingjax_dirty": bool(_git("status", "--porcelain", "bearingjax").strip()),
            "bearingjax_diff_sha1": hashlib.sha1(diff).hexdigest() if diff else None,
            "bearingjax_untracked": _git(
                "ls-files", "--others", "--exclude-standard", "bearingjax"
            ).split(),
        }
    except Exception as e:  # noqa: BLE001  (provenance must never stop a benchmark)
        return {"error": repr(e)}


def _version(package):
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return None


def provenance() -> dict:
    """When, where and with what a benchmark runs; call it at the start, :func:`finish` at the
    end. The git state is read now, once the library is imported: it is the code being timed."""
    return {
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "started_unix": time.time(),
        "hostname": socket.gethostname(),
        "cpus": os.cpu_count(),
        "load_average_start": os.getloadavg(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "versions": {p: _version(p) for p in PACKAGES},
        "jax_backend": jax.default_backend(),
        "xla_flags": os.environ.get("XLA_FLAGS"),
        "xla_cpu_tuning": _config.XLA_CPU_TUNING,
        "git": git_state(),
    }


def finish(prov: dict) -> dict:
    """`prov` with the end time, the load average at the end and the elapsed wall time."""
    end = time.time()
    return prov | {
        "finished": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "load_average_end": os.getloadavg(),
        "elapsed_s": end - prov["started_unix"],
    }


def header(name: str, prov: dict) -> str:
    """``name: jax ..., diffrax ..., N CPUs, load average (...); bearingjax at <commit>``."""
    v, git = prov["versions"], prov["git"]
    dirty = " + uncommitted changes" if git.get("bearingjax_dirty") else ""
    return (
        f"{name}: jax {v['jax']}, diffrax {v['diffrax']}, {prov['cpus']} CPUs, load average "
        f"{prov['load_average_start']}; bearingjax at {str(git.get('commit'))[:7]}{dirty}"
    )


# ---- tables ----------------------------------------------------------------------------------
def cell(value, spec: str = "") -> str:
    """A table cell: ``None`` is empty, a string stays as it is, a number gets `spec`."""
    if value is None:
        return ""
    return value if isinstance(value, str) else format(value, spec)


def format_table(head, rows, specs=None, ratio=None, markdown=False) -> list[str]:
    """The lines of a table of `rows` (sequences of cells) under the column titles `head`.

    **Arguments:**

    - `specs`: one format spec per column for numbers (see :func:`cell`); default none.
    - `ratio`: ``(title, column, baseline_row)`` adds a column ``row[column] /
      rows[baseline_row][column]`` (``.2f``; empty where either is not a number).
    - `markdown`: ``| a | b |`` rows under a ``|---|`` line; otherwise columns padded to a
      common width (the first left-aligned, the others right-aligned), `` | `` between them,
      and a line of dashes under the titles.
    """
    head, rows = list(head), [list(r) for r in rows]
    specs = list(specs) if specs is not None else [""] * len(head)
    if ratio is not None:
        title, col, base = ratio
        b = rows[base][col]
        for r in rows:
            ok = all(isinstance(x, (int, float)) and x == x for x in (r[col], b)) and b != 0
            r.append(r[col] / b if ok else None)
        head.append(title)
        specs.append(".2f")
    cells = [[cell(v, s) for v, s in zip(r, specs)] for r in rows]
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        return lines + ["| " + " | ".join(c) + " |" for c in cells]
    widths = [max([len(h)] + [len(c[i]) for c in cells]) for i, h in enumerate(head)]

    def joined(cs):
        return " | ".join(
            x.ljust(w) if i == 0 else x.rjust(w) for i, (x, w) in enumerate(zip(cs, widths))
        )

    line = joined(head)
    return [line, "-" * len(line), *map(joined, cells)]


def print_table(head, rows, specs=None, ratio=None, markdown=False) -> None:
    """Print :func:`format_table`."""
    print("\n".join(format_table(head, rows, specs, ratio, markdown)))
