"""Progress that suits its output (bearingjax._progress): an animated bar on a terminal, a few
plain lines (start, every 10 %, end) elsewhere, nothing with ``BEARINGJAX_NO_PROGRESS=1``; the
same lines from inside a compiled Diffrax solve (jit, grad, vmap), with unchanged results.

Sizes: a scalar linear ODE, 1000 fixed steps (compiles in about a second)."""

import io
import re
import sys

import diffrax
import jax
import jax.numpy as jnp
import pytest

from bearingjax._progress import LineProgressMeter, progress, solve_meter

LINE = re.compile(r"^(\w+): (\d+) % \(\S+ of \S+ [\w ]+, \d+\.\d s\)(, stopped)?$")


class FakeTerminal(io.StringIO):
    def isatty(self):
        return True


@pytest.fixture
def stderr(monkeypatch, capsys):
    """What the test wrote to standard error (pytest's capture: not a terminal) so far."""
    monkeypatch.delenv("BEARINGJAX_NO_PROGRESS", raising=False)
    return lambda: capsys.readouterr().err


def percents(text, label):
    lines = text.splitlines()
    assert all(LINE.match(x) for x in lines), lines
    assert all(x.startswith(f"{label}: ") for x in lines), lines
    return [int(LINE.match(x).group(2)) for x in lines]


def test_plain_lines_when_not_a_terminal(stderr):
    p = progress("monte_carlo", 250, "samples")
    for _ in range(250):
        p.update(1)
    p.close()
    err = stderr()
    assert percents(err, "monte_carlo") == list(range(0, 101, 10))
    assert err.splitlines()[3].startswith("monte_carlo: 30 % (75 of 250 samples, ")


def test_plain_lines_resume_and_stop(stderr):
    p = progress("monte_carlo", 10, "samples", initial=4)  # a resumed store: 4 done before
    p.update(2)
    p.close()  # stopped at 60 %
    err = stderr()
    assert percents(err, "monte_carlo") == [40, 60, 60]
    assert err.splitlines()[-1].endswith(", stopped")


def test_bar_on_a_terminal(monkeypatch):
    pytest.importorskip("tqdm")
    monkeypatch.delenv("BEARINGJAX_NO_PROGRESS", raising=False)
    tty = FakeTerminal()
    monkeypatch.setattr(sys, "stderr", tty)
    p = progress("monte_carlo", 100, "samples")
    for _ in range(100):
        p.update(1)
    p.close()
    assert "\r" in tty.getvalue() and "100/100" in tty.getvalue()
    assert not LINE.match(tty.getvalue().splitlines()[0])
    assert isinstance(solve_meter(True, 1.0), diffrax.TqdmProgressMeter)


def test_switched_off(monkeypatch, stderr):
    monkeypatch.setenv("BEARINGJAX_NO_PROGRESS", "1")
    assert progress("monte_carlo", 10, "samples") is None
    assert isinstance(solve_meter(True, 1.0), diffrax.NoProgressMeter)
    monkeypatch.delenv("BEARINGJAX_NO_PROGRESS")
    assert progress("monte_carlo", 10, "samples", enabled=False) is None
    assert isinstance(solve_meter(False, 1.0), diffrax.NoProgressMeter)
    assert isinstance(solve_meter(True, 1.0), LineProgressMeter)
    assert stderr() == ""


def decay(a, meter):
    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(lambda t, y, a: -a * y),
        diffrax.Tsit5(),
        0.0,
        0.5,
        5e-4,
        jnp.ones(()),
        args=a,
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=2000,
        progress_meter=meter,
    )
    return sol.ys[-1]


def test_solve_meter_prints_tenths_from_inside_the_compiled_solve(stderr):
    meter = solve_meter(True, 0.5)
    assert isinstance(meter, LineProgressMeter)
    plain = float(decay(1.0, diffrax.NoProgressMeter()))  # exp(-0.5)
    for run, expected in (
        (lambda: jax.jit(decay)(1.0, meter), plain),
        (lambda: jax.jit(decay)(1.0, meter), plain),  # the compiled solve again
        (lambda: jax.grad(decay)(1.0, meter), -0.5 * plain),  # d/da exp(-0.5 a)
        (lambda: jax.vmap(decay, in_axes=(0, None))(jnp.array([1.0, 2.0]), meter)[0], plain),
    ):
        stderr()
        assert float(run()) == pytest.approx(expected, rel=1e-9)
        err = stderr()
        assert percents(err, "simulate") == list(range(0, 101, 10))
        assert "simulate: 30 % (0.15 of 0.5 s simulated, " in err
