"""What each Monte Carlo sample keeps: band levels of the rotor velocity and the bearing forces,
the amplitudes of the Table 3 lines of the sampled components, the smallest contact load, the
result code (never the time series).

Damping. With the paper's numerical damping alone the rocking modes never decay and the
start-up transient dominates short records: pass a physical damping, e.g.
`prepare(spindle, damping=modal_damping(spindle, 0.02))` (2 % modal damping, the default
suggested here), and discard a `transient` of a few time constants `1 / (zeta omega_n)`.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np

from .._checks import safe_sqrt
from .._dynamics import simulate
from .._frequencies import line_contexts, principal_lines
from .._linear import LinearModel
from .._model import RotorModel
from .._results import is_successful
from .._spectrum import Band, band_rms, iso15242_bands, window_function
from .._waviness import Waviness
from .distributions import sample_waviness
from .linear import LinearMCModel, SpectralMCModel, linear_sample_summary


@dataclasses.dataclass(frozen=True)
class SummarySpec:
    """What each sample keeps (static: hashable, part of the compiled structure)."""

    duration: float
    transient: float
    sample_rate: float
    band_names: tuple
    band_edges: tuple  # ((low, high), ...) Hz
    lines: tuple  # per bearing: ((name, frequency_hz, direction), ...)
    window: str = "hann"
    simulate_options: tuple = ()  # sorted (name, value) pairs passed to simulate


def _bands(bands, sample_rate):
    if bands is None:
        bands = iso15242_bands()
        if sample_rate < 2 * 10_000.0:
            raise ValueError(
                f"sample_rate = {sample_rate:g} Hz: the ISO 15242 high band (1.8-10 kHz) needs "
                ">= 20 kHz; sample faster or pass bands="
            )
    names, edges = [], []
    for i, b in enumerate(bands):
        if isinstance(b, Band):
            names.append(b.name)
            edges.append((float(b.low_hz), float(b.high_hz)))
        else:
            lo, hi = b
            names.append(f"band{i}")
            edges.append((float(lo), float(hi)))
    for (lo, hi), name in zip(edges, names):
        if not 0 <= lo < hi or hi > 0.5 * sample_rate * (1 + 1e-9):
            raise ValueError(
                f"band {name!r} [{lo}, {hi}) Hz must satisfy 0 <= low < high <= "
                f"Nyquist = {0.5 * sample_rate:g} Hz"
            )
    return tuple(names), tuple(edges)


def _lines(model, distribution, duration, sample_rate, harmonics=1):
    """Table 3 lines of the sampled components, per bearing, above twice the resolution and
    below Nyquist; duplicates (same frequency and direction) merged."""
    dists = distribution if isinstance(distribution, (tuple, list)) else (distribution,)
    ctxs = line_contexts(model)
    out = []
    for k, d in enumerate(dists):
        lines, seen = [], set()
        for comp, order in [] if d is None else d.components():
            for ln in principal_lines(ctxs[k], comp, order, harmonics):
                f = float(ln.frequency)
                if not (2.0 / duration <= f < 0.5 * sample_rate):
                    continue
                tag = (round(f, 3), ln.direction)
                if tag in seen:
                    continue
                seen.add(tag)
                name = f"b{k}.line.{ln.label}.{ln.direction}.{f:.1f}Hz"
                lines.append((name, f, ln.direction))
        out.append(tuple(lines))
    return tuple(out)


def _project(x, freq, dt, window):
    """Complex amplitude of `x` `(n,)` at `freq` (Hz) by a windowed DFT at that exact
    frequency (`2 / sum(w) sum w x e^{-i 2 pi f t}`): a line at `freq` reads its amplitude."""
    n = x.shape[-1]
    wn = np.asarray(window_function(window, n), float)
    w = jnp.asarray(wn)
    t = jnp.arange(n, dtype=float) * dt
    x = x - jnp.mean(x, axis=-1, keepdims=True)
    ph = 2 * jnp.pi * freq * t
    scale = 2.0 / float(np.sum(wn))
    return scale * jnp.sum(w * x * jnp.cos(ph), -1), -scale * jnp.sum(w * x * jnp.sin(ph), -1)


def sample_summary(model: RotorModel, distribution, spec: SummarySpec, key) -> dict:
    """Summaries of one sample drawn with `key` (vmappable, differentiable in the
    distribution's parameters). Keys: `b{k}.velocity_radial.{band}` (m/s),
    `b{k}.velocity_axial.{band}`, `b{k}.force_radial.{band}` (N), `b{k}.force_axial.{band}`,
    line amplitudes of the velocity `b{k}.line.{label}.{direction}.{f}Hz` (m/s),
    `b{k}.min_contact_load` (N), `steps` and `result` (the code's integer value).

    Radial levels are direction-averaged single-axis levels, `sqrt((L_x^2 + L_y^2) / 2)`
    (the reading of one radial transducer for a circular whirl); the rotor velocity at bearing
    `k` (axial position `a`) is `(xdot + a thetadot_y, ydot - a thetadot_x, zdot)`.

    A [`bearingjax.LinearModel`][] (or `_montecarlo.linear.LinearMCModel`) as `model` gives the
    first-order summaries instead (`method="linear"`: `_montecarlo.linear.linear_sample_summary`),
    a `_montecarlo.linear.SpectralMCModel` the spectral engine's (`method="spectral"`).
    """
    if isinstance(model, (LinearModel, LinearMCModel, SpectralMCModel)):
        return linear_sample_summary(model, distribution, spec, key)
    w = sample_waviness(distribution, key)
    if isinstance(w, Waviness):
        w = (w,)
    res = simulate(
        model,
        w,
        spec.duration,
        transient=spec.transient,
        sample_rate=spec.sample_rate,
        throw=False,
        **dict(spec.simulate_options),
    )
    ok = is_successful(res.result)
    qd = jnp.where(ok, res.qdot, 0.0)
    loads = jnp.where(ok, res.loads, 0.0)
    dt = 1.0 / spec.sample_rate
    edges = jnp.asarray(spec.band_edges, float)
    out = {}
    for k, pos in enumerate(model.spindle.positions):
        v = jnp.stack([qd[:, 0] + pos * qd[:, 4], qd[:, 1] - pos * qd[:, 3], qd[:, 2]])
        f = jnp.stack([loads[:, k, 0], loads[:, k, 1], loads[:, k, 2]])
        for what, sig in (("velocity", v), ("force", f)):
            lv = band_rms(sig, edges, dt, window=spec.window)  # (3, B)
            rad = safe_sqrt(0.5 * (lv[0] ** 2 + lv[1] ** 2))
            for i, name in enumerate(spec.band_names):
                out[f"b{k}.{what}_radial.{name}"] = rad[i]
                out[f"b{k}.{what}_axial.{name}"] = lv[2, i]
        for name, freq, direction in spec.lines[k] if k < len(spec.lines) else ():
            if direction == "axial":
                re, im = _project(v[2], freq, dt, spec.window)
                out[name] = safe_sqrt(re**2 + im**2)
            else:
                rx, ix = _project(v[0], freq, dt, spec.window)
                ry, iy = _project(v[1], freq, dt, spec.window)
                out[name] = safe_sqrt(0.5 * (rx**2 + ix**2 + ry**2 + iy**2))
        out[f"b{k}.min_contact_load"] = res.min_contact_load[k]
    out = {k_: jnp.where(ok, v_, jnp.nan) for k_, v_ in out.items()}
    out["steps"] = res.steps
    out["result"] = res.result._value
    return out


def summary_spec(
    model, distribution, duration, transient, sample_rate, bands, window, simulate_options
) -> "SummarySpec":
    """What each sample keeps: record settings, band edges, the Table 3 lines to project on."""
    names, edges = _bands(bands, float(sample_rate))
    return SummarySpec(
        float(duration),
        float(transient),
        float(sample_rate),
        names,
        edges,
        _lines(model, distribution, float(duration), float(sample_rate)),
        window,
        tuple(sorted((simulate_options or {}).items())),
    )
