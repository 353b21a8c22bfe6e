"""Monte Carlo by the first-order frequency-domain path: per-sample summaries from the lines of
[`bearingjax.linear_response`][], with the columns and meaning of the time solve's
`sample_summary` (`monte_carlo(..., method="linear")`).

Each sample draws its waviness exactly as the time solve does (same key, same draws) and takes
the complex amplitude of every first-order line of the rotor velocity at each bearing and of each
bearing's forces from the [`bearingjax.LinearModel`][] (computed once per study). Lines at one
frequency (within `FREQ_TOL`) add as complex numbers first; a static (0 Hz) line is the
mean, which the time solve removes, and is left out of every band.

Band levels. A pure line of amplitude `A` at `f` carries `A^2 / 2` of mean square. With
`leakage="window"` (the default, what `monte_carlo` uses) that power is spread over the bins
of the record the time solve would analyse (`n = round(duration sample_rate)` samples, its
window) exactly as the window's kernel spreads a steady line: a band gets
`A^2 / 2 sum_{q in band} c_q (|g(q - b)|^2 + |g(q + b)|^2) / ENBW` (`b = f n dt` the line's
position in bins, `g` the window's normalised transform, `c_q = 1/2` at 0 Hz and Nyquist,
`ENBW` the equivalent noise bandwidth: the sum over all bins is `A^2 / 2` whatever `b`).
So a line within a main lobe (2 bins for Hann, `2 / duration` Hz) of a band edge is split
between the two bands as the time solve's [`bearingjax.band_rms`][] splits it, and a line
above Nyquist aliases into the bins the record would put it in. Distinct lines add their
powers (incoherently): exact for lines more than a main lobe apart; the time solve's levels of
two lines closer than that beat with their relative phase. Not modelled: the time solve removes
each record's mean before the window, and the mean of a line `b` bins from 0 Hz (up to
`A / (pi b)`) then shows in bins 0-1 (0.3 % of the line's RMS at 32 bins, more for lines near 0
Hz); the start-up transient; every effect of second order (harmonics, sidebands). On the paper's
spindle at 0.1 um (tests/test_mc_linear.py) the upper band, which holds the lines, agrees with
the time solve within 4e-4 and the lines within 2.4e-3. With `leakage="none"` each line's
`A^2 / 2` goes entirely to the band `[low, high)` containing `f` (the infinite-record
levels; the time solve's tend to them as the record grows, except for lines on an edge).

With `leakage="record"` (what `method="spectral"` uses) the record itself is synthesised from
the lines at its sample times and goes through `band_rms` as the time solve's does: lines add
coherently (close lines beat as they do there), and the mean removal, the window and aliasing
are exact. It costs `lines x samples` per channel, against `lines` for the weights above.

Line columns (`b{k}.line.{label}.{direction}.{f}Hz`): the exact first-order amplitude of the
lines at that frequency (axial `|V_z|`, radial `sqrt((|V_x|^2 + |V_y|^2) / 2)`), without the
leakage of neighbouring lines that the time solve's windowed projection picks up. A Table 3 line
of second order (e.g. ball waviness's `C` at `f_c`, harmonics) reads its first-order value 0.

Smallest contact load `b{k}.min_contact_load`: a first-order *lower bound*. Each ball's inner
and outer contact loads are linearised about the operating point by forward-mode AD through the
same ball equations ([`bearingjax.internal.ball_inputs`][], [`bearingjax.internal.solve_balls`][],
implicit derivatives): `dQ = J_q(psi) q(t) + J_p dp(t)` with `J_q(psi) = sum_m B_m e^{i m psi}`
(`m = -1, 0, 1`, the balls' Jacobians at one instant Fourier-transformed, as
[`bearingjax.linearise`][] does for the loads) and `J_p` the same for every ball. For ball
`j` this is a sum of lines (the rotor's lines shifted by `m f_c`, the race waviness under the
ball at `l (f_c - f_r)`, its own waviness at `l f_b`, its oversize at 0 Hz); lines at one
frequency add as complex numbers, and the bound is `Q_0 + (static part) - sum |line
amplitudes|`, the least over balls and both contacts: no instant of the first-order load is
below it, and the time solve's record minimum (a finite record) lies above it to first order. A
bound at or below 0 means a ball may unload, where the linear path does not apply: that sample
gets `contact_lost` (a conservative call: the time solve may keep the ball loaded).

`steps` is 0 and `result` the code: the linearisation's (`linearisation_not_time_invariant`,
`ball_equilibrium_not_converged`, `nonfinite_value`), the balls' contact linearisation's (the
same codes), `contact_lost` as above, or `nonfinite_value`; a failed sample has NaN summaries,
as in the time solve.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._ball import solve_balls
from .._bearing import ContactPerturbation, ball_inputs
from .._checks import safe_sqrt
from .._custom_types import Array
from .._housing import housing_slots, relative_q
from .._linear import PERTURBATIONS, LinearModel, _cis, linear_response, linearise
from .._results import RESULTS, first_failure, is_successful, raise_if_failed
from .._spectral import SERIES_RTOL, SpectralModel, _spectral, spectral_model
from .._spectrum import _COSINE_SUM, band_rms, equivalent_noise_bandwidth
from .._spectrum import _dirichlet as _dirichlet_np
from .._waviness import LINE_FAMILY, RACE_COMPONENTS, Waviness
from .distributions import sample_waviness

LEAKAGE = ("window", "none", "record")
FREQ_TOL = 1e-6  # Hz (plus 1e-9 relative): lines closer than this are one line
BALL_RTOL = 1e-6  # largest relative difference between the balls' contact linearisations


def _tol(f):
    return FREQ_TOL + 1e-9 * jnp.abs(f)


def _abs2(z):
    return jnp.real(z) ** 2 + jnp.imag(z) ** 2


def _c(x):
    return jnp.asarray(x).astype(complex)


# --------------------------------------------------------------- grouping lines by frequency


def _groups(f):
    """Group ids of frequencies `f` (N,) (equal within `_tol`), the groups' frequencies
    and a mask of the groups in use (N,): `segment_sum(x, ids, N)` adds each group."""
    n = f.shape[0]
    order = jnp.argsort(f)
    fs = f[order]
    new = jnp.concatenate([jnp.ones(1, bool), jnp.diff(fs) > _tol(fs[1:])])
    ids = jnp.zeros(n, int).at[order].set(jnp.cumsum(new) - 1)
    count = jax.ops.segment_sum(jnp.ones(n), ids, n)
    used = count > 0
    fg = jax.ops.segment_sum(f, ids, n) / jnp.where(used, count, 1.0)
    return ids, fg, used


def _group_sum(x, ids):
    """Sum of `x` (N, ...) over each group (N, ...)."""
    return jax.ops.segment_sum(x, ids, x.shape[0])


# ------------------------------------------------------------------------- band weights


def _dirichlet(x, n):
    s = jnp.sin(0.5 * x)
    small = jnp.abs(s) < 1e-12
    c = jnp.cos(0.5 * x)
    return jnp.where(
        small,
        n * jnp.cos(0.5 * n * x) / jnp.where(small, c, 1.0),
        jnp.sin(0.5 * n * x) / jnp.where(small, 1.0, s),
    )


def _kernel_power(window, n, nu):
    """`|g(nu)|^2`: the normalised power response of the `n`-sample window at `nu` bins
    (`window_kernel` in jnp)."""
    theta = 2 * jnp.pi * nu / n
    r = jnp.zeros_like(theta)
    r0 = 0.0
    for j, aj in enumerate(_COSINE_SUM[window]):
        beta = 2 * np.pi * j / (n - 1)
        r = r + 0.5 * aj * (_dirichlet(theta - beta, n) + _dirichlet(theta + beta, n))
        r0 += aj * float(_dirichlet_np(np.asarray(beta), n))
    return (r / r0) ** 2


def band_weights(frequencies, spec, leakage: str = "window") -> Array:
    """Fraction `(lines, bands)` of each line's mean square `A^2 / 2` that the band level
    of `linear_sample_summary` counts (module docstring); 0 Hz lines get none."""
    if leakage not in LEAKAGE:
        raise ValueError(f"leakage must be one of {LEAKAGE}, got {leakage!r}")
    f = jnp.asarray(frequencies, float)
    edges = np.asarray(spec.band_edges, float)  # (B, 2)
    moving = (f > _tol(f))[:, None]
    if leakage == "none":
        lo, hi = jnp.asarray(edges[:, 0]), jnp.asarray(edges[:, 1])
        inside = (f[:, None] >= lo) & (f[:, None] < hi)
        return jnp.where(inside & moving, 1.0, 0.0)
    n = int(round(spec.duration * spec.sample_rate))
    q = np.arange(n // 2 + 1)
    fq = q * spec.sample_rate / n
    cq = np.ones(q.size)
    cq[0] = 0.5
    if n % 2 == 0:
        cq[-1] = 0.5
    mask = (fq[None, :] >= edges[:, :1]) & (fq[None, :] < edges[:, 1:])  # (B, bins)
    b = f * (n / spec.sample_rate)
    qq = jnp.asarray(q, float)
    k = _kernel_power(spec.window, n, qq - b[:, None]) + _kernel_power(
        spec.window, n, qq + b[:, None]
    )  # (lines, bins)
    w = (k * jnp.asarray(cq)) @ jnp.asarray(mask.T, float)
    return jnp.where(moving, w / equivalent_noise_bandwidth(spec.window, n), 0.0)


# ------------------------------------------------------- first-order ball contact loads


class BallLinearisation(eqx.Module):
    """First-order contact loads of the balls of each bearing, about the operating point.

    - `contact`: `(bearings, 2)` inner and outer contact load of every ball (N).
    - `dq`: `(bearings, 3, 2, 5)` complex `B_m` (`m = -1, 0, 1`): `dQ/dq` of a ball at
      azimuth `psi` is `sum_m B_m e^{i m psi}`.
    - `dp`: `(bearings, 2, 7)`: `dQ` per unit of each `PERTURBATIONS` input of the
      ball itself (the same for every ball).
    - `variation`: largest relative difference between the balls (0 for alike balls);
      `result`: a [`bearingjax.RESULTS`][] code.
    """

    contact: Array
    dq: Array
    dp: Array
    variation: Array
    result: RESULTS


def ball_linearisation(lin: LinearModel) -> BallLinearisation:
    """The balls' contact loads linearised by forward-mode AD at `lin`'s `q0` (cage angle 0:
    ball `j` at `2 pi j / Z`) through the ball equations of the time solve."""
    model = lin.model
    sp = model.spindle
    contact, dq, dp, var, oks = [], [], [], [], []
    m = jnp.arange(-1, 2, dtype=float)
    for k, (b, bm) in enumerate(zip(sp.bearings, model.bearings)):
        z = b.n_balls
        phi = 2 * np.pi * np.arange(z) / z
        cp, spp = jnp.asarray(np.cos(phi)), jnp.asarray(np.sin(phi))
        sign = jnp.asarray(sp.contact_signs[k], float)

        def forces(q, p, b=b, bm=bm, cp=cp, spp=spp, sign=sign, k=k):
            inp = ball_inputs(
                b,
                q,
                cp,
                spp,
                sp.positions[k],
                sign,
                bm.offset,
                perturbation=ContactPerturbation(*p),
                rotating=sp.rotating,
            )
            st = solve_balls(inp, bm.ctx)
            f = jnp.stack([st.inner_force, st.outer_force])  # (2, Z)
            return f, (f, jnp.all(st.converged))

        p0 = jnp.zeros((len(PERTURBATIONS), z))
        (jq, jp), (f0, ok) = jax.jacfwd(forces, argnums=(0, 1), has_aux=True)(lin.q0, p0)
        # jq (2, Z, 5); jp (2, Z, 7, Z): ball j's loads per unit input of ball j'.
        jp = jnp.einsum("cjpj->cjp", jp)
        e = _cis(-m[:, None] * jnp.asarray(phi)[None, :])  # (3, Z)
        bmat = jnp.einsum("mj,cji->mci", e, _c(jq)) / z  # (3, 2, 5)
        recon = jnp.real(jnp.einsum("mj,mci->cji", jnp.conj(e), bmat))
        d = jnp.mean(jp, axis=1)  # (2, 7)
        f_mean = jnp.mean(f0, axis=1)
        scale_q = jnp.maximum(jnp.max(jnp.abs(jq)), 1e-300)
        scale_p = jnp.maximum(jnp.max(jnp.abs(jp)), 1e-300)
        var.append(
            jnp.max(
                jnp.stack(
                    [
                        jnp.max(jnp.abs(recon - jq)) / scale_q,
                        jnp.max(jnp.abs(jp - d[:, None, :])) / scale_p,
                        jnp.max(jnp.abs(f0 - f_mean[:, None])) / jnp.max(jnp.abs(f0)),
                    ]
                )
            )
        )
        contact.append(f_mean)
        dq.append(bmat)
        dp.append(d)
        oks.append(ok)
    variation = jnp.max(jnp.stack(var))
    ok = jnp.all(jnp.stack(oks))
    contact, dq, dp = jnp.stack(contact), jnp.stack(dq), jnp.stack(dp)
    finite = (
        jnp.all(jnp.isfinite(contact))
        & jnp.all(jnp.isfinite(jnp.abs(dq)))
        & jnp.all(jnp.isfinite(dp))
    )
    result = first_failure(
        (~ok, RESULTS.ball_equilibrium_not_converged),
        (~finite, RESULTS.nonfinite_value),
        (~(variation <= BALL_RTOL), RESULTS.linearisation_not_time_invariant),
    )
    return BallLinearisation(contact, dq, dp, variation, result)


_ball_linearisation_jit = eqx.filter_jit(ball_linearisation)


def _ball_terms(lin, bl, res, k, w):
    """Frequencies (T,) Hz and complex amplitudes (T, 2, Z) of the first-order contact loads of
    bearing `k`'s balls (the module docstring's lines, before grouping)."""
    sp = lin.model.spindle
    z = sp.bearings[k].n_balls
    phi = jnp.asarray(2 * np.pi * np.arange(z) / z)
    fc = lin.cage_speed[k] / (2 * jnp.pi)
    fb = lin.spin_speed[k] / (2 * jnp.pi)
    wi, wo = lin.race_speeds[0], lin.race_speeds[1]
    freqs, amps = [], []
    # The rotor's lines (relative to its housing's, if any), seen by ball j at azimuth
    # psi_j = omega_c t + phi_j.
    slots = housing_slots(sp)
    q = res.q if k not in slots else relative_q(res.q, res.housing_q[:, slots[k]])
    for mi, m in enumerate((-1, 0, 1)):
        a = jnp.einsum("ci,li->lc", bl.dq[k, mi], q)  # (L, 2)
        amps.append(a[:, :, None] * _cis(m * phi)[None, None, :])
        freqs.append(res.frequencies + m * fc)
    if w is not None:
        d = bl.dp[k].astype(complex)  # (2, 7)
        for ch, name in enumerate(RACE_COMPONENTS):  # input ch of ContactPerturbation
            race = getattr(w, name)
            wr = wi if LINE_FAMILY[name] == "inner" else wo
            if not race.orders:
                continue
            ls = jnp.asarray(race.orders, float)
            c = _c(race.amplitudes)[:, None] * _cis(
                race.phases[:, None] + ls[:, None] * phi[None, :]
            )  # (n, Z)
            amps.append(d[None, :, ch, None] * c[:, None, :])
            freqs.append(ls * (lin.cage_speed[k] - wr) / (2 * jnp.pi))
        bw = w.balls
        if bw.orders:
            sign = jnp.asarray([(-1.0) ** o for o in bw.orders])
            c = _c(bw.amplitudes) * _cis(bw.phases)  # (Z, n)
            coef = d[None, :, 4] + _c(sign)[:, None] * d[None, :, 5]  # (n, 2)
            amps.append(coef[:, :, None] * c.T[:, None, :])
            freqs.append(jnp.asarray(bw.orders, float) * fb)
        amps.append((d[:, 6][:, None] * _c(w.oversize)[None, :])[None])
        freqs.append(jnp.zeros(1))
    f = jnp.concatenate(freqs)
    a = jnp.concatenate(amps, axis=0)
    # Fold to one-sided: Re(A e^{i 2 pi f t}) = Re(conj(A) e^{i 2 pi |f| t}).
    a = jnp.where((f < 0)[:, None, None], jnp.conj(a), a)
    return jnp.abs(f), a


def _contact_bound(lin, bl, res, k, w):
    """First-order lower bound of bearing `k`'s smallest contact load over all time (N)."""
    f, a = _ball_terms(lin, bl, res, k, w)
    ids, fg, used = _groups(f)
    s = _group_sum(a, ids)  # (T, 2, Z)
    static = jnp.where(used & (fg <= _tol(fg)), 1.0, 0.0)[:, None, None]
    moving = jnp.where(used & (fg > _tol(fg)), 1.0, 0.0)[:, None, None]
    shift = jnp.sum(static * jnp.real(s), axis=0)  # (2, Z)
    swing = jnp.sum(moving * safe_sqrt(_abs2(s)), axis=0)
    return jnp.min(bl.contact[k][:, None] + shift - swing)


# -------------------------------------------------------------------------- the summary


class LinearMCModel(eqx.Module):
    """What the chunks of `monte_carlo(..., method="linear")` run: the [`bearingjax.LinearModel`][]
    `lin`, its balls' `BallLinearisation` `balls` (both computed once) and the band
    `leakage` (static, `LEAKAGE`). Build with [`bearingjax.internal.linear_model_for`][]."""

    lin: LinearModel
    balls: BallLinearisation
    leakage: str = eqx.field(static=True, default="window")


class SpectralMCModel(eqx.Module):
    """What the chunks of `monte_carlo(..., method="spectral")` run: a `LinearMCModel`'s parts
    and the engine's [`bearingjax.SpectralModel`][] `spectral` (a class of its own, so that
    the fingerprints of stored first-order runs stay as they were)."""

    lin: LinearModel
    balls: BallLinearisation
    spectral: SpectralModel
    leakage: str = eqx.field(static=True, default="record")


def linear_sample_summary(
    lin: LinearModel | LinearMCModel, distribution, spec, key, leakage: str | None = None
) -> dict:
    """The first-order counterpart of `sample_summary`: the same
    keys and meaning (module docstring for how bands, lines and the contact load are read), for
    the waviness drawn with `key` (the time solve's draw). Vmappable, differentiable in the
    distribution's parameters.

    **Arguments:** `lin`: a `LinearMCModel` ([`bearingjax.internal.linear_model_for`][], computed
    once) or a [`bearingjax.LinearModel`][] (its balls are then linearised here: under `vmap` once
    per call); `distribution`, `spec`, `key` as `sample_summary`; `leakage`:
    `"window"` (default: band levels of the record `spec` describes, its window's leakage
    included) or `"none"` (each line entirely in the band holding its frequency); default the
    `LinearMCModel`'s.
    """
    sm = None
    if isinstance(lin, SpectralMCModel):
        lin, bl, leakage, sm = lin.lin, lin.balls, leakage or lin.leakage, lin.spectral
    elif isinstance(lin, LinearMCModel):
        lin, bl, leakage = lin.lin, lin.balls, leakage or lin.leakage
    elif isinstance(lin, LinearModel):
        bl = ball_linearisation(lin)
    else:
        raise TypeError(f"lin must be a LinearModel (bj.linearise(model)), got {type(lin)}")
    leakage = leakage or ("record" if sm is not None else "window")
    w = sample_waviness(distribution, key)
    if isinstance(w, Waviness):
        w = (w,) + (None,) * (len(lin.model.spindle.bearings) - 1)
    if sm is None:
        res = linear_response(lin, w, throw=False)
    else:  # the spectral engine: second-order lines too, its own check (residual, contacts)
        res = _spectral(sm, w, True, jnp.asarray(SERIES_RTOL, float))
    f = res.frequencies
    ids, fg, used = _groups(f)
    if leakage == "record":
        # The record the time solve's summary analyses, synthesised from the lines at its
        # sample times (lines add coherently: close lines beat as in the time solve; the mean
        # removal, window and aliasing are band_rms's own).
        n = int(round(spec.duration * spec.sample_rate))
        dt = 1.0 / spec.sample_rate
        ts = spec.transient + jnp.arange(n, dtype=float) * dt
        rot = _cis((2 * jnp.pi) * f[None, :] * ts[:, None])  # (n, L): the model's only
        edges = jnp.asarray(spec.band_edges, float)

        def levels(sig):  # (L, 3) complex -> (3, B) band mean squares
            x = jnp.real(rot @ sig).T  # (3, n)
            return band_rms(x, edges, dt, window=spec.window) ** 2

    else:
        wts = band_weights(fg, spec, leakage) * jnp.where(used, 1.0, 0.0)[:, None]  # (L, B)

        def levels(sig):
            return (0.5 * _abs2(_group_sum(sig, ids))).T @ wts

    omega = jax.lax.complex(jnp.zeros_like(f), 2 * jnp.pi * f)
    vq = omega[:, None] * res.q  # (L, 5) velocity amplitudes
    out = {}
    bounds = []
    slots = housing_slots(lin.model.spindle)
    for k, pos in enumerate(lin.model.spindle.positions):
        pc = _c(pos)
        v = jnp.stack([vq[:, 0] + pc * vq[:, 4], vq[:, 1] - pc * vq[:, 3], vq[:, 2]], axis=1)
        fo = res.loads[:, k, :3]
        for what, sig in (("velocity", v), ("force", fo)):
            ms = levels(sig)  # (3, B) mean squares
            rad = safe_sqrt(0.5 * (ms[0] + ms[1]))
            ax = safe_sqrt(ms[2])
            for i, name in enumerate(spec.band_names):
                out[f"b{k}.{what}_radial.{name}"] = rad[i]
                out[f"b{k}.{what}_axial.{name}"] = ax[i]
        for name, freq, direction in spec.lines[k] if k < len(spec.lines) else ():
            near = jnp.abs(f - freq) <= _tol(jnp.asarray(freq)) + 1e-6 * freq
            a = jnp.sum(jnp.where(near[:, None], v, jnp.zeros((), complex)), axis=0)
            if direction == "axial":
                out[name] = safe_sqrt(_abs2(a[2]))
            else:
                out[name] = safe_sqrt(0.5 * (_abs2(a[0]) + _abs2(a[1])))
        if k in slots:  # the pickup on its housing
            ms = levels(omega[:, None] * res.housing_q[:, slots[k]])
            rad, ax = safe_sqrt(0.5 * (ms[0] + ms[1])), safe_sqrt(ms[2])
            for i, name in enumerate(spec.band_names):
                out[f"b{k}.housing_velocity_radial.{name}"] = rad[i]
                out[f"b{k}.housing_velocity_axial.{name}"] = ax[i]
        bounds.append(_contact_bound(lin, bl, res, k, w[k]))
        out[f"b{k}.min_contact_load"] = bounds[-1]
    finite = jnp.all(jnp.stack([jnp.all(jnp.isfinite(x)) for x in out.values()]))
    code = first_failure(
        (~is_successful(res.result), res.result),
        (~is_successful(bl.result), bl.result),
        (jnp.any(jnp.stack(bounds) <= 0.0), RESULTS.contact_lost),
        (~finite, RESULTS.nonfinite_value),
    )
    ok = is_successful(code)
    out = {k_: jnp.where(ok, v_, jnp.nan) for k_, v_ in out.items()}
    out["steps"] = jnp.zeros((), int)
    out["result"] = code._value
    return out


# ---------------------------------------------------------------- monte_carlo's method=


METHODS = ("time", "linear", "spectral")
FREQUENCY_METHODS = ("linear", "spectral")


def split_linear(model, method):
    """`(rotor model, given)` for `monte_carlo(..., method=...)`: `given` is the
    [`bearingjax.LinearModel`][] or `LinearMCModel` passed as `model` (then its rotor model is
    returned), else None."""
    if method not in METHODS:
        raise ValueError(f"method = {method!r} must be one of {METHODS}")
    if isinstance(model, SpectralModel):
        if method == "linear":
            raise ValueError(
                "a SpectralModel runs with method='spectral' or 'time' only (pass its .model)"
            )
        return model.model, model  # the time solve reuses it for its start and its levels
    if isinstance(model, SpectralMCModel):
        if method != "spectral":
            raise ValueError("a SpectralMCModel runs with method='spectral' only")
        return model.lin.model, model
    if isinstance(model, (LinearModel, LinearMCModel)):
        if method not in FREQUENCY_METHODS:
            raise ValueError(
                f"a LinearModel runs with method in {FREQUENCY_METHODS} only (pass its .model)"
            )
        lin = model.lin if isinstance(model, LinearMCModel) else model
        return lin.model, model
    return model, None


def linear_model_for(model, lin=None, leakage: str | None = None, method: str = "linear"):
    """The `LinearMCModel` the chunks of `method="linear"` or `"spectral"` run, from `lin` (a
    [`bearingjax.LinearModel`][], [`bearingjax.SpectralModel`][] or a `LinearMCModel`) or
    `linearise(model)`; raises [`bearingjax.SolverError`][] where the linearisation or
    the balls' contact linearisation does not apply (e.g. `linearisation_not_time_invariant`)."""
    given = leakage
    if leakage is None:
        leakage = "record" if method == "spectral" else "window"
    if leakage not in LEAKAGE:
        raise ValueError(f"leakage must be one of {LEAKAGE}, got {leakage!r}")
    if method not in FREQUENCY_METHODS:
        raise ValueError(f"method = {method!r} must be one of {FREQUENCY_METHODS}")
    sm = None
    if isinstance(lin, SpectralModel):
        sm, lin = lin, lin.lin
    if isinstance(lin, SpectralMCModel):
        sm = lin.spectral if sm is None else sm
    if isinstance(lin, (LinearMCModel, SpectralMCModel)):
        lin, bl, leakage = lin.lin, lin.balls, given or lin.leakage
    else:
        if lin is None:
            lin = linearise(model, throw=False)
        bl = None
    raise_if_failed(
        lin.result,
        "monte_carlo(method='linear')",
        detail="The first-order path does not apply here; use method='time'.",
    )
    if bl is None:
        bl = _ball_linearisation_jit(lin)
    raise_if_failed(
        bl.result,
        "monte_carlo(method='linear'): the balls' contact linearisation",
        detail=f"(relative difference between balls {float(bl.variation):.3g}); use method='time'.",
    )
    if method == "spectral" and sm is None:
        sm = spectral_model(lin, throw=False)
        raise_if_failed(
            sm.result,
            "monte_carlo(method='spectral'): the second derivatives",
            detail="The spectral engine does not apply here; use method='time'.",
        )
    if method == "spectral":
        return SpectralMCModel(lin, bl, sm, leakage)
    return LinearMCModel(lin, bl, leakage)
