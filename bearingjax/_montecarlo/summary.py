"""What each Monte Carlo sample keeps: band levels of the rotor velocity and the bearing forces,
the amplitudes of the Table 3 lines of the sampled components, the smallest contact load, the
result code (never the time series).

Levels. By default (`levels="steady"`) the band levels and lines are the steady state's: each
sample starts on the spectral engine's steady state and its record's leakage is corrected by
the engine's lines (`sample_summary`). `levels="record"` keeps each record's own levels.

Damping. With the paper's numerical damping alone the rocking modes barely decay: pass a
physical damping, e.g. `prepare(spindle, damping=modal_damping(spindle, 0.02))` (2 % modal
damping, what a `Spindle` gets here). A sample started at rest is read after the settle time
`settle_time(model)`, about `7 / (zeta omega_n)` of the slowest mode.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._checks import safe_sqrt
from .._dynamics import simulate
from .._frequencies import line_contexts, principal_lines
from .._housing import housed
from .._linear import LinearModel, _cis
from .._model import RotorModel
from .._results import code_names, is_successful
from .._spectral import SERIES_RTOL, SpectralModel, _spectral
from .._spectrum import Band, band_rms, iso15242_bands, window_function
from .._waviness import Waviness
from .distributions import sample_waviness
from .linear import (
    LinearMCModel,
    SpectralMCModel,
    _abs2,
    _group_sum,
    _groups,
    _tol,
    band_weights,
    linear_sample_summary,
)

LEVELS = ("steady", "record")
SETTLE_REDUCTION = 1e-3  # the start-up transient's decay before a record started at rest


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
    # "steady": the steady state's levels (see `sample_summary`); "record": the record's own.
    levels: str = "record"
    # s of transient before a record started at rest: the samples the engine refuses
    # (levels="steady"); see `settle_time`.
    settle: float = 0.0


class TimeMCModel(eqx.Module):
    """What the chunks of `monte_carlo(method="time", levels="steady")` run: the rotor model
    `model` and the spectral engine's [`bearingjax.SpectralModel`][] `spectral` (computed once
    per study), which gives every sample its steady state to start on and to correct the
    record's leakage with (`sample_summary`)."""

    model: RotorModel
    spectral: SpectralModel
    # False: only the start (levels="record" with simulate_options={"y0": "steady"}).
    correct: bool = eqx.field(static=True, default=True)


def _product_sum(a, b):
    """`a @ b` as an elementwise product summed over the inner axis. XLA:CPU runs a matrix
    product on a thread pool whose size (the CPUs the process may use) changes its summation
    order; a fused reduction sums in one order. So the steady levels are bit-identical in a
    worker process pinned to one CPU and in a process with all of them."""
    return jnp.sum(a[:, :, None] * b[None, :, :], axis=1)


def settle_time(model: RotorModel, reduction: float = SETTLE_REDUCTION) -> float:
    """Time (s) for the slowest free mode of the linearised rotor (`M q'' + (G + C) q' + K q =
    0` about the operating point, gyroscopic coupling included) to decay by `reduction`:
    `ln(1 / reduction) / min(-Re lambda)`; inf where a mode does not decay."""
    k = np.asarray(model.stiffness, float)
    c = np.asarray(model.gyro + model.damping, float)
    mi = np.asarray(model.mass_inv, float)
    a = np.block([[np.zeros((5, 5)), np.eye(5)], [-mi @ k, -mi @ c]])
    rate = float(np.min(-np.linalg.eigvals(a).real))
    return float(np.log(1.0 / reduction) / rate) if rate > 0 else float("inf")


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
    `b{k}.min_contact_load` (N), `steps` and `result` (the code's integer value); for a bearing
    in a housing body (`Spindle.housings`) also
    `b{k}.housing_velocity_radial.{band}` and `b{k}.housing_velocity_axial.{band}` (m/s).

    Radial levels are direction-averaged single-axis levels, `sqrt((L_x^2 + L_y^2) / 2)`
    (the reading of one radial transducer for a circular whirl); the rotor velocity at bearing
    `k` (axial position `a`) is `(xdot + a thetadot_y, ydot - a thetadot_x, zdot)`.

    Steady-state levels (`spec.levels == "steady"`, `model` a `TimeMCModel`). The sample's
    spectral-engine response `e(t)` (its lines, [`bearingjax.spectral_response`][]) gives the
    time solve its start, `y0 = e(0)`, so that no start-up transient is integrated, and
    corrects the record: with `x(t)` the record and `d = x - e` what the engine lacks
    (third-order lines, its own error), a band's mean square is

        MS_steady(e) + sum_{lines in band} Re(conj(A_l) delta_l) + MS_record(d),

    where `MS_steady(e)` is the sum of `A_l^2 / 2` of the engine's lines in `[low, high)` (no
    leakage), `delta_l` the windowed projection of `d` at line `l`'s frequency (each line's
    correction to first order in `d`: `|A + delta|^2 / 2`), and `MS_record(d)` what
    `band_rms` reads from `d` (window, mean removal, beating). So the record's leakage and
    beating enter only through `d`, small where the engine holds, and short records give the
    steady state's levels. (The form `MS_record(x) - MS_record(e) + MS_steady(e)` does not:
    the strong lines' leakage into a weak band, 400 times the band's level on a 20 ms record
    of the paper's spindle, multiplies the engine's 1e-5 error on them, and the low band came
    out 20-100 % low.) A line column is the engine's exact line plus the windowed projection
    of `d`.
    The output key `steady` (bool) is False where the engine refused the sample (its code): that
    sample started at rest and kept its record's levels (`run_chunk` recomputes it).

    A [`bearingjax.LinearModel`][] (or `_montecarlo.linear.LinearMCModel`) as `model` gives the
    first-order summaries instead (`method="linear"`: `_montecarlo.linear.linear_sample_summary`),
    a `_montecarlo.linear.SpectralMCModel` the spectral engine's (`method="spectral"`).
    """
    if isinstance(model, (LinearModel, LinearMCModel, SpectralMCModel)):
        return linear_sample_summary(model, distribution, spec, key)
    sm, correct = None, False
    if isinstance(model, TimeMCModel):
        model, sm, correct = model.model, model.spectral, model.correct
    w = sample_waviness(distribution, key)
    if isinstance(w, Waviness):
        w = (w,)
    options = dict(spec.simulate_options)
    n = int(round(spec.duration * spec.sample_rate))
    dt = 1.0 / spec.sample_rate
    if sm is not None:  # the engine's steady state: the start, and the record's control variate
        nb = len(model.spindle.bearings)
        eng = _spectral(sm, tuple(w) + (None,) * (nb - len(w)), True, jnp.asarray(SERIES_RTOL))
        steady = is_successful(eng.result)
        start = eng.state_at(0.0)
        options["y0"] = jnp.where(steady, start, jnp.zeros_like(start))
    if correct:
        fe = eng.frequencies
        ids, fg, used = _groups(fe)
        wts = band_weights(fg, spec, "none") * jnp.where(used, 1.0, 0.0)[:, None]  # (L, B)
        ts = spec.transient + jnp.arange(n, dtype=float) * dt
        rot = _cis((2 * jnp.pi) * fe[None, :] * ts[:, None])  # (n, L)
        iw = jax.lax.complex(jnp.zeros_like(fe), 2 * jnp.pi * fe)[:, None]
        vq = iw * eng.q

        wn = np.asarray(window_function(spec.window, n), float)
        w_proj = jnp.asarray(wn * (2.0 / np.sum(wn)))  # the line projection's weights
        line_wts = wts[ids]  # (L, B): each line's band, its group's

        def steady_levels(sig, lv, lines):
            """Steady-state levels `(3, B)` of the record `sig` `(3, n)` (its own levels `lv`)
            from the engine's `lines` `(L, 3)` (see the docstring), and the engine's record
            `(3, n)`."""
            xe = jnp.real(_product_sum(rot, lines)).T
            d = sig - xe
            dm = d - jnp.mean(d, axis=1, keepdims=True)
            delta = _product_sum(jnp.conj(rot).T, (w_proj[None, :] * dm).T.astype(complex))
            cross = _product_sum(jnp.real(jnp.conj(lines) * delta).T, line_wts)  # (3, B)
            ms_e = _product_sum(0.5 * _abs2(_group_sum(lines, ids)).T, wts)  # (3, B)
            ms = ms_e + cross + band_rms(d, edges, dt, window=spec.window) ** 2
            return jnp.where(steady, safe_sqrt(jnp.maximum(ms, 0.0)), lv), xe

    res = simulate(
        model,
        w,
        spec.duration,
        transient=spec.transient,
        sample_rate=spec.sample_rate,
        throw=False,
        **options,
    )
    ok = is_successful(res.result)
    qd = jnp.where(ok, res.qdot, 0.0)
    loads = jnp.where(ok, res.loads, 0.0)
    edges = jnp.asarray(spec.band_edges, float)
    out = {}
    for k, pos in enumerate(model.spindle.positions):
        v = jnp.stack([qd[:, 0] + pos * qd[:, 4], qd[:, 1] - pos * qd[:, 3], qd[:, 2]])
        f = jnp.stack([loads[:, k, 0], loads[:, k, 1], loads[:, k, 2]])
        if correct:
            pc = jnp.asarray(pos).astype(complex)
            ve = jnp.stack([vq[:, 0] + pc * vq[:, 4], vq[:, 1] - pc * vq[:, 3], vq[:, 2]], 1)
            lines_e = {"velocity": ve, "force": eng.loads[:, k, :3]}  # (L, 3) complex
            engine_record = {}  # the engine's lines at the record's instants, (3, n)
        for what, sig in (("velocity", v), ("force", f)):
            lv = band_rms(sig, edges, dt, window=spec.window)  # (3, B)
            if correct:
                lv, engine_record[what] = steady_levels(sig, lv, lines_e[what])
            rad = safe_sqrt(0.5 * (lv[0] ** 2 + lv[1] ** 2))
            for i, name in enumerate(spec.band_names):
                out[f"b{k}.{what}_radial.{name}"] = rad[i]
                out[f"b{k}.{what}_axial.{name}"] = lv[2, i]
        if correct:
            de = v - engine_record["velocity"]  # the record less the engine's
        for name, freq, direction in spec.lines[k] if k < len(spec.lines) else ():
            parts = []
            for c in (2,) if direction == "axial" else (0, 1):
                re, im = _project(v[c], freq, dt, spec.window)
                if correct:  # the engine's exact line plus the difference's projection
                    near = jnp.abs(fe - freq) <= _tol(jnp.asarray(freq)) + 1e-6 * freq
                    a = jnp.sum(jnp.where(near, lines_e["velocity"][:, c], 0.0 + 0.0j))
                    a = a * _cis(jnp.asarray(2 * jnp.pi * freq * spec.transient))
                    dre, dim = _project(de[c], freq, dt, spec.window)
                    re = jnp.where(steady, dre + jnp.real(a), re)
                    im = jnp.where(steady, dim + jnp.imag(a), im)
                parts += [re, im]
            if direction == "axial":
                out[name] = safe_sqrt(parts[0] ** 2 + parts[1] ** 2)
            else:
                rx, ix, ry, iy = parts
                out[name] = safe_sqrt(0.5 * (rx**2 + ix**2 + ry**2 + iy**2))
        out[f"b{k}.min_contact_load"] = res.min_contact_load[k]
    # A housed bearing's housing (`Spindle.housings`): the pickup on it, its velocity's bands
    # (steady levels corrected by the engine's lines as the rotor's are).
    for j, k in enumerate(housed(model.spindle)):
        sig = jnp.where(ok, res.housing_qdot[:, j], 0.0).T
        lv = band_rms(sig, edges, dt, window=spec.window)
        if correct:
            lv = steady_levels(sig, lv, iw * eng.housing_q[:, j])[0]
        rad = safe_sqrt(0.5 * (lv[0] ** 2 + lv[1] ** 2))
        for i, name in enumerate(spec.band_names):
            out[f"b{k}.housing_velocity_radial.{name}"] = rad[i]
            out[f"b{k}.housing_velocity_axial.{name}"] = lv[2, i]
    out = {k_: jnp.where(ok, v_, jnp.nan) for k_, v_ in out.items()}
    out["steps"] = res.steps
    out["result"] = res.result._value
    if sm is not None:
        out["steady"] = steady
    return out


def summary_spec(
    model,
    distribution,
    duration,
    transient,
    sample_rate,
    bands,
    window,
    simulate_options,
    levels: str = "record",
    settle: float = 0.0,
) -> "SummarySpec":
    """What each sample keeps: record settings, band edges, the Table 3 lines to project on."""
    if levels not in LEVELS:
        raise ValueError(f"levels = {levels!r} must be one of {LEVELS}")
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
        levels,
        float(settle),
    )


# The record a study keeps by default. With steady-state levels a short record suffices (the
# engine's control variate takes the leakage; experiments/mc_record_convergence.py); the
# record's own levels need a resolution fine against the bands' widths.
DEFAULT_DURATION = {"steady": 0.02, "record": 0.1}
MIN_BINS = {"record": 8, "steady": 4}  # bins of the narrowest band below which a record is
# warned about: a record's own levels need a fine resolution; the steady levels' correction
# needs little (measured on the paper's spindle, ISO bands: 5 bins 1.2 %, 2.5 bins 4.3 %)


def study_setup(
    model,
    lin,
    distribution,
    method,
    levels,
    duration,
    transient,
    sample_rate,
    bands,
    window,
    simulate_options,
):
    """`(chunk model, SummarySpec)` of a study (`monte_carlo`, `sensitivity`): the defaults of
    `duration` and `transient` for `levels`, the model the chunks run (a `TimeMCModel`,
    `LinearMCModel` or `SpectralMCModel`), and a warning where the record cannot give the
    levels asked for. `model` is a prepared [`bearingjax.RotorModel`][], `lin` what
    `split_linear` returned (a [`bearingjax.SpectralModel`][] given for the time solve is
    reused, not recomputed)."""
    import warnings

    from .._spectral import spectral_model
    from .linear import linear_model_for

    if levels not in LEVELS:
        raise ValueError(f"levels = {levels!r} must be one of {LEVELS}")
    _bands(bands, float(sample_rate))  # refused before any compilation
    options = dict(simulate_options or {})
    settle = settle_time(model)
    chunk_model = model
    if method == "time" and levels == "steady":
        if "y0" in options:
            raise ValueError(
                "simulate_options['y0']: levels='steady' starts every sample on the spectral "
                "engine's steady state; pass levels='record' to choose the start"
            )
        why = None
        try:
            sm = lin if isinstance(lin, SpectralModel) else spectral_model(model, throw=False)
            if not bool(is_successful(sm.result)):
                why = f"its code {code_names(sm.result).item()}"
        except ValueError as e:  # e.g. external loads, fewer than 5 balls
            why = str(e)
        if why is None:
            chunk_model = TimeMCModel(model, sm)
        else:
            warnings.warn(
                f"levels='steady' needs the spectral engine, which does not apply here ({why}): "
                "the band levels are those of each record, started at rest after the settle "
                f"time {settle:.3g} s (levels='record')",
                stacklevel=3,
            )
            levels = "record"
    if method == "time" and levels == "record" and options.get("y0") == "steady":
        # Each sample's start from the engine computed once per study, not per sample.
        sm = lin if isinstance(lin, SpectralModel) else spectral_model(model, throw=False)
        if bool(is_successful(sm.result)):
            del options["y0"]
            chunk_model = TimeMCModel(model, sm, correct=False)
            simulate_options = options
    if duration is None:
        duration = DEFAULT_DURATION[levels]
    rest = method == "time" and levels == "record" and not isinstance(chunk_model, TimeMCModel)
    rest = rest and "y0" not in options
    if transient is None:
        transient = 0.0 if levels == "steady" or not rest else settle
        if not np.isfinite(transient):
            raise ValueError(
                "transient: the rotor has an undamped mode (no start-up transient decays); "
                "prepare it with damping, e.g. damping=modal_damping(spindle, 0.02), or pass "
                "transient="
            )
    spec = summary_spec(
        model,
        distribution,
        duration,
        transient,
        sample_rate,
        bands,
        window,
        simulate_options,
        levels,
        settle if np.isfinite(settle) else 0.0,
    )
    width = min(hi - lo for lo, hi in spec.band_edges)
    if (method == "time" or levels == "record") and width * spec.duration < MIN_BINS[levels]:
        warnings.warn(
            f"duration = {spec.duration:g} s: the narrowest band ({width:g} Hz) holds "
            f"{width * spec.duration:.3g} bins of the record, fewer than {MIN_BINS[levels]} "
            f"(levels={levels!r}); its level depends on leakage and on the beating of close "
            f"lines. Use a record of at least {MIN_BINS[levels] / width:.3g} s"
            + (", or levels='steady'" if levels == "record" else ""),
            stacklevel=3,
        )
    if levels == "record":
        if rest and spec.transient < settle:
            warnings.warn(
                f"transient = {spec.transient:g} s: the slowest mode of the rotor decays to "
                f"{SETTLE_REDUCTION:g} of its start in {settle:.3g} s; the record's levels "
                "include the start-up transient. Use transient >= that, or levels='steady'",
                stacklevel=3,
            )
    if method != "time":
        leakage = "none" if levels == "steady" else None
        chunk_model = linear_model_for(model, lin, leakage=leakage, method=method)
    return chunk_model, spec
