"""Progress of long work, suited to where it is shown: on a terminal an animated bar (tqdm, or
Diffrax's meters inside a compiled solve), elsewhere (a log file, a pipe, a notebook's
captured output) a few plain lines on standard error: the start, every 10 %, the end, e.g.
``simulate: 30 % (0.015 of 0.05 s simulated, 12.0 s)``. ``BEARINGJAX_NO_PROGRESS=1`` turns all of
it off.

:func:`progress` is the host-side helper (Monte Carlo chunks); :func:`solve_meter` the
``progress_meter=`` of a Diffrax solve (``simulate``), which calls the same helper from inside
the compiled program.
"""

from __future__ import annotations

import functools
import os
import sys
import threading
import time

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax.experimental import io_callback
from jaxtyping import Array


def disabled() -> bool:
    """Whether ``BEARINGJAX_NO_PROGRESS=1`` turns progress off."""
    return os.environ.get("BEARINGJAX_NO_PROGRESS") == "1"


def on_terminal(stream=None) -> bool:
    """Whether `stream` (default: the current standard error) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError, OSError):  # no isatty, or a closed stream
        return False


class LineProgress:
    """Plain progress lines: one at the start, one each time another 10 % is done, one at the
    end; `total` units of work (`unit`, e.g. ``"samples"`` or ``"s simulated"``)."""

    def __init__(self, label: str, total: float, unit: str, initial: float = 0, stream=None):
        self.label, self.total, self.unit = label, float(total), unit
        self.stream = sys.stderr if stream is None else stream
        self.done = float(initial)
        self.start = time.perf_counter()
        self.closed = False
        self._decile = self._tenths()
        self._line()

    def _tenths(self) -> int:
        frac = self.done / self.total if self.total > 0 else 1.0
        return int(np.floor(10 * min(max(frac, 0.0), 1.0) + 1e-9))

    def _line(self, note: str = ""):
        pct = 100.0 * (self.done / self.total if self.total > 0 else 1.0)
        wall = time.perf_counter() - self.start
        print(
            f"{self.label}: {pct:.0f} % ({_number(self.done)} of {_number(self.total)} "
            f"{self.unit}, {wall:.1f} s){note}",
            file=self.stream,
            flush=True,
        )

    def set(self, done: float):
        """Move to `done` units (progress never goes back)."""
        if self.closed:
            return
        self.done = max(self.done, min(float(done), self.total))
        tenths = self._tenths()
        if tenths > self._decile:
            self._decile = tenths
            self._line()

    def update(self, n: float = 1):
        """Add `n` units."""
        self.set(self.done + n)

    def close(self):
        """The end line: 100 %, or where the work stopped."""
        if self.closed:
            return
        self.closed = True
        if self.done >= self.total:
            if self._decile < 10:
                self._line()
        else:
            self._line(", stopped")


def progress(label: str, total: float, unit: str, *, initial: float = 0, enabled: bool = True):
    """Progress over `total` units of work, shown on standard error: a tqdm bar when that is a
    terminal (and tqdm is installed), else :class:`LineProgress`. None when not `enabled` or
    ``BEARINGJAX_NO_PROGRESS=1``. The object has ``update(n)`` and ``close()``."""
    if not enabled or disabled():
        return None
    if on_terminal():
        try:
            from ._optional import optional_import

            tqdm = optional_import("tqdm.auto", "a progress bar").tqdm
        except ImportError:
            pass
        else:
            return tqdm(total=total, initial=initial, unit=unit.split()[0], desc=label)
    return LineProgress(label, total, unit, initial=initial)


def _number(x: float) -> str:
    return str(int(x)) if float(x).is_integer() and abs(x) < 1e15 else f"{x:.3g}"


# ---- inside a compiled Diffrax solve ------------------------------------------------------------


def solve_meter(enabled: bool, t1, label: str = "simulate") -> diffrax.AbstractProgressMeter:
    """The ``progress_meter=`` of a Diffrax solve from 0 to `t1` (s): ``NoProgressMeter`` when
    not `enabled` (or ``BEARINGJAX_NO_PROGRESS=1``); on a terminal Diffrax's
    ``TqdmProgressMeter`` (``TextProgressMeter`` without tqdm); elsewhere
    :class:`LineProgressMeter`."""
    if not enabled or disabled():
        return diffrax.NoProgressMeter()
    if on_terminal():
        from ._optional import available

        if available("tqdm"):
            return diffrax.TqdmProgressMeter()
        return diffrax.TextProgressMeter()
    return LineProgressMeter(label=label, total=jnp.asarray(t1, float))


class _LineMeterState(eqx.Module):
    index: Array  # which host-side LineProgress (int32 scalar)
    tenths: Array  # the last tenth reported (int32 scalar)


class LineProgressMeter(diffrax.AbstractProgressMeter):
    """A Diffrax progress meter that prints :class:`LineProgress` lines (start, every 10 %,
    end) through host callbacks: one callback per tenth of the solve, not per step. `total`
    is the solve's end time (s; the start is 0), an array so that it is not part of the
    compiled structure. Under ``vmap`` the host callback runs every step and reports the
    slowest batch element."""

    label: str = eqx.field(static=True)
    total: Array
    unit: str = eqx.field(static=True, default="s simulated")

    def init(self) -> _LineMeterState:
        index = io_callback(
            functools.partial(_meters.open, self.label, self.unit),
            jax.ShapeDtypeStruct((), jnp.int32),
            self.total,
            ordered=False,
        )
        return _LineMeterState(index=index, tenths=jnp.zeros((), jnp.int32))

    def step(self, state: _LineMeterState, progress) -> _LineMeterState:
        tenths = jnp.floor(10 * progress).astype(jnp.int32)

        def report(_):
            # The returned tenths thread the callbacks in order (and keep them alive).
            return jax.pure_callback(
                _meters.step, tenths, state.index, progress, tenths, vmap_method="expand_dims"
            )

        new = jax.lax.cond(tenths > state.tenths, report, lambda _: state.tenths, None)
        return _LineMeterState(index=state.index, tenths=new)

    def close(self, state: _LineMeterState):
        jax.debug.callback(_meters.close, state.index, state.tenths)


class _Meters:
    """The host side of :class:`LineProgressMeter`: one :class:`LineProgress` per running
    solve."""

    def __init__(self):
        self.lock = threading.Lock()
        self.count = 0
        self.lines = {}  # index -> LineProgress

    def open(self, label, unit, total):
        with self.lock:
            self.count += 1
            self.lines[self.count] = LineProgress(label, float(np.max(total)), unit)
            return np.asarray(self.count, np.int32)

    def step(self, index, progress, tenths):
        with self.lock:
            line = self.lines.get(int(np.max(index)))  # None: e.g. a backward pass
            if line is not None:
                line.set(float(np.min(progress)) * line.total)
            return tenths

    def close(self, index, tenths):
        del tenths
        with self.lock:
            line = self.lines.pop(int(np.max(index)), None)
            if line is not None:
                line.set(line.total)
                line.close()


_meters = _Meters()
