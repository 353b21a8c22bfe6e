"""The misfit: model spectra against a measured one, on bands around the unknowns' lines.

The unknowns ([`bearingjax.Unknown`][]) are chosen waviness amplitudes and phases of chosen
bearings; everything else is known (the template). Amplitudes are parametrised by their logarithm
(so they stay positive without clipping), phases are free angles (only cos/sin of them enter the
model). The band residuals compare model and measured spectra around the lines the unknown
components produce (Table 3), on log amplitude (magnitude spectra) or on the real and imaginary
parts (order-tracked spectra), plus a small broadband term. Three compiled programs evaluate
it for a batch of starts: loss and gradient (reverse mode through Diffrax, checkpointed, and
the implicit ball equilibria), loss and spectra (no derivatives), residual Jacobian (forward
mode, one tangent per unknown).
"""

from dataclasses import dataclass

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._channels import with_stations
from .._dynamics import simulate
from .._frequencies import line_contexts, principal_lines
from .._housing import housed
from .._linear import linearise
from .._model import RotorModel
from .._spectral import spectral_model
from .._waviness import COMPONENTS, LINE_FAMILY
from .measured import _spectrum_jnp
from .noise import deviance_residual, effective_averages_of, rice_reference, rice_residual
from .nuisance import nuisance_values, response, scale_damping, scale_speed, with_preload
from .welch import (
    gamma_nll,
    gamma_reference,
    line_segments,
    line_welch,
    record_samples,
    welch_core,
)

# Floor of the log-amplitude misfit, relative to the strongest band bin of the channel: bins
# more than 60 dB below it count little, as below a measurement's dynamic range. (With a floor
# of 1e-6, bins at 1e-5 of the peak, at the edges of the Hann main lobe, dominated the misfit
# and carried the start-up transient, not the waviness.)
FLOOR = 1e-3
# Lines below this many bins are left out of the bands: the lowest bins hold the start-up
# transient's drift and the removed mean.
MIN_LINE_BINS = 4.0
_RIGID_CHANNELS = ("x", "y", "z", "theta_x", "theta_y")
_LOAD_CHANNELS = ("Fx", "Fy", "Fz", "Mx", "My")


@dataclass(frozen=True)
class Unknown:
    """One unknown: `bearing` index, waviness `component` (one of `COMPONENTS`), `order`,
    `kind` `"amplitude"` (m) or `"phase"` (rad). For ball waviness, `ball` selects one
    ball; None means the parameter is shared by all balls (their amplitudes are scaled together,
    or their phases shifted together)."""

    bearing: int
    component: str
    order: int
    kind: str = "amplitude"
    ball: int | None = None

    def __post_init__(self):
        if self.component not in COMPONENTS:
            raise ValueError(f"component must be one of {COMPONENTS}, got {self.component!r}")
        if self.kind not in ("amplitude", "phase"):
            raise ValueError(f"kind must be 'amplitude' or 'phase', got {self.kind!r}")

    @property
    def name(self) -> str:
        b = "" if self.ball is None else f" ball {self.ball}"
        return f"bearing {self.bearing} {self.component} l={self.order}{b} {self.kind}"

    @property
    def lines_key(self) -> tuple:
        """`(bearing, line component, order)`: what fixes the unknown's lines."""
        return (self.bearing, LINE_FAMILY[self.component], self.order)


def set_values(waviness, unknowns, values):
    """Put physical `values` (amplitudes in m, phases in rad) of the unknowns into a copy of the
    template waviness tuple."""
    ws = list(waviness)
    for i, u in enumerate(unknowns):
        if not isinstance(u, Unknown):  # a nuisance parameter (speed, gain)
            continue
        v = values[i]
        w = ws[u.bearing]
        comp = getattr(w, u.component)
        if u.order not in comp.orders:
            raise ValueError(f"{u.name}: order {u.order} is not in the template {comp.orders}")
        i = comp.orders.index(u.order)
        leaf = "amplitudes" if u.kind == "amplitude" else "phases"
        arr = getattr(comp, leaf)
        if u.component == "balls":
            col = arr[:, i]
            if u.ball is not None:
                new = arr.at[u.ball, i].set(v)
            elif u.kind == "amplitude":
                # shared scale: keep the template's ball-to-ball pattern, set the mean
                mean = jnp.mean(col)
                pattern = jnp.where(mean > 0, col / jnp.where(mean > 0, mean, 1.0), 1.0)
                new = arr.at[:, i].set(pattern * v)
            else:
                new = arr.at[:, i].set(col - jnp.mean(col) + v)
        else:
            new = arr.at[i].set(v)
        w = eqx.tree_at(lambda w_, c=u.component, lf=leaf: getattr(getattr(w_, c), lf), w, new)
        ws[u.bearing] = w
    return tuple(ws)


def template_values(template, unknowns) -> np.ndarray:
    """The unknowns' values in a waviness tuple (mean over balls for a shared ball parameter)."""
    out = []
    for u in unknowns:
        comp = getattr(template[u.bearing], u.component)
        i = comp.orders.index(u.order)
        arr = comp.amplitudes if u.kind == "amplitude" else comp.phases
        if u.component == "balls":
            out.append(float(jnp.mean(arr[:, i]) if u.ball is None else arr[u.ball, i]))
        else:
            out.append(float(arr[i]))
    return np.array(out)


def channel_names(model) -> list:
    """The model's channels (rotor at the mass centre, loads per bearing, each housing's
    displacement, velocity and acceleration); rotor channels at any axial station (`"x@0.05"`,
    `bearingjax._channels`) are accepted too."""
    kinds = ("", "v", "a")
    housings = [f"h{a}{n}[{k}]" for k in housed(model.spindle) for a in kinds for n in "xyz"]
    return (
        list(_RIGID_CHANNELS)
        + [f"{n}[{k}]" for k in range(len(model.bearings)) for n in _LOAD_CHANNELS]
        + housings
    )


def component_lines(model, bearing, component, order, f=None) -> list:
    """Principal lines (Table 3, first two harmonics) of one waviness component (`component` in
    `"inner"`/`"outer"`/`"ball"`); with a grid `f`, only those inside it (lines below
    `MIN_LINE_BINS` bins are left out)."""
    lines = principal_lines(line_contexts(model)[bearing], component, order, 2)
    if f is None:
        return lines
    df = f[1] - f[0]
    return [ln for ln in lines if MIN_LINE_BINS * df < ln.frequency < f[-1]]


def line_frequencies(model, bearing, component, order, f=None) -> np.ndarray:
    return np.array([ln.frequency for ln in component_lines(model, bearing, component, order, f)])


def labelled_lines(model, unknowns, f) -> list:
    """`(frequency, label)` of the unknowns' lines inside the band, for plots."""
    return [
        (
            float(ln.frequency),
            f"b{k} {comp} l={order}: {ln.label} {ln.frequency:.0f} Hz {ln.direction}",
        )
        for k, comp, order in sorted({u.lines_key for u in unknowns})
        for ln in component_lines(model, k, comp, order, f)
    ]


def band_mask(model, unknowns, f, half_width_bins) -> np.ndarray:
    """Bins within +-`half_width_bins` of the lines of the unknowns' components."""
    df = f[1] - f[0]
    mask = np.zeros(f.shape, bool)
    for key in {u.lines_key for u in unknowns}:
        for fl in line_frequencies(model, *key, f):
            mask |= np.abs(f - fl) <= half_width_bins * df
    if not mask.any():
        raise ValueError(
            "the unknown components produce no line inside the measured band "
            f"(0 to {f[-1]:.0f} Hz in {df:.1f} Hz bins)"
        )
    return mask


class Problem(eqx.Module):
    """Everything the loss needs, as a pytree: arrays are traced, the structure is static, so
    the compiled loss is reused by every identification of the same structure (e.g. the noise
    seeds of a Monte Carlo study)."""

    model: RotorModel
    template: tuple
    measured: tuple  # one spectrum per channel
    scale: jax.Array  # per channel: the largest measured amplitude in the bands
    broad_scale: jax.Array  # per channel: the largest measured amplitude above the lowest bins
    band: jax.Array  # indices of the band bins
    broadband_weight: jax.Array
    unknowns: tuple = eqx.field(static=True)
    names: tuple = eqx.field(static=True)
    is_complex: bool = eqx.field(static=True)
    # "likelihood" (Gaussian for complex spectra, Rice for magnitudes, `noise.py`), "log" or
    # "linear" (magnitude spectra: log or absolute amplitude; complex: real and imaginary parts)
    misfit: str = eqx.field(static=True)
    n: int = eqx.field(static=True)  # samples of the simulated record
    n_bins: int = eqx.field(static=True)  # bins of the measured grid (may stop below Nyquist)
    rate: float = eqx.field(static=True)
    transient: float = eqx.field(static=True)
    rtol: float = eqx.field(static=True)
    atol: float = eqx.field(static=True)
    # "time": the Diffrax solve; "linear": the first-order frequency-domain path (`linear`
    # holds its LinearModel, linearised once per problem); "spectral": the spectral engine
    # (`linear` holds its SpectralModel).
    method: str = eqx.field(static=True, default="time")
    linear: object = None
    # the likelihood's noise: sigma per channel and band bin, the Rice references (a*, g(a*),
    # g''(a*)) of the measured magnitudes; `keep`: 1 for the bins of the broadband term, 0 for
    # the lines left out (declared or detected)
    sigma: jax.Array | None = None
    rice: tuple | None = None
    keep: jax.Array | None = None
    # the nuisances' Gaussian priors on their logarithms (`nuisance.py`): the indices of the
    # nuisance parameters in `unknowns`, the prior means (log, relative to the model's speed or
    # gain 1) and sigmas; appended to the residual vector as `(theta - mean) / sigma`
    prior_index: tuple = eqx.field(static=True, default=())
    prior_mean: jax.Array | None = None
    prior_sigma: jax.Array | None = None
    # `(cage, spin)` exponents of the speed's kinematic scaling (`nuisance.scale_speed`)
    speed_exponents: tuple | None = None
    # the linearisation's derivatives in the preload's logarithm (`nuisance.preload_slope`)
    preload_slope: tuple | None = None
    # a Welch spectrum (`welch.py`): `averages` segments of `n` samples, `hop` apart, worth
    # `k_eff` independent ones; the likelihood of a magnitude is then the averaged power's
    # Gamma (`rice` holds its references)
    averages: int = eqx.field(static=True, default=1)
    hop: int = eqx.field(static=True, default=0)
    k_eff: float = eqx.field(static=True, default=1.0)

    @property
    def log_amplitude(self) -> bool:
        return self.misfit == "log"

    @property
    def band_size(self) -> int:
        return int(self.band.shape[0]) * len(self.names) * (2 if self.is_complex else 1)


# The last few models' linearisations (first-order, and with the spectral engine's second
# derivatives: seconds of work): every fit of the same model reuses them (e.g. the records of
# a coverage study). Keyed by identity; the model is held so that its id stays its own.
_LINEARISED: dict = {}


def _linearised(model, method):
    if method not in ("linear", "spectral"):
        return None
    key = (id(model), method)
    hit = _LINEARISED.get(key)
    if hit is not None and hit[0] is model:
        return hit[1]
    lin = linearise(model) if method == "linear" else spectral_model(model)
    while len(_LINEARISED) >= 4:
        _LINEARISED.pop(next(iter(_LINEARISED)))
    _LINEARISED[key] = (model, lin)
    return lin


def make_problem(
    model,
    measured,
    template,
    unknowns,
    fitted,
    transient,
    band_bins,
    broadband_weight,
    rtol,
    atol,
    amplitude="log",
    sample_rate=None,
    method="time",
    noise=None,
    linear=None,
    model_error=0.0,
) -> Problem:
    """The loss's pytree: bands around the lines of `unknowns`, parameters `fitted`; the record
    from the measured grid and its sample rate (`sample_rate`, or the spectrum's own); the
    model spectra from `method` (`"time"`, `"spectral"` or `"linear"`); the misfit
    `amplitude` (`"likelihood"`, which needs `noise`, a `NoiseFloor`; `"log"`, `"linear"`).
    The bins `noise.excluded` (lines the model lacks) are left out of the bands and the
    broadband term. `linear`: the linearisation to use (default: `model`'s, cached).
    `model_error`: the model's relative error on a line, in quadrature with the noise."""
    names = tuple(measured.channels)
    f = np.asarray(measured.frequencies)
    rate, n = measured.record(sample_rate)
    mask = band_mask(model, unknowns, f, band_bins)
    if noise is not None:
        mask &= ~noise.excluded
        if not mask.any():
            raise ValueError("every bin of the unknowns' bands is excluded (Exclusions)")
    if amplitude == "likelihood" and noise is None:
        raise ValueError("the likelihood misfit needs a noise floor (estimate_noise)")
    dtype = complex if measured.is_complex else float
    band_idx = np.nonzero(mask)[0]
    sigma = rice = keep = None
    if noise is not None:
        keep = jnp.asarray((~noise.excluded).astype(float))
    if amplitude == "likelihood":
        sig = np.stack([np.asarray(noise.sigma[k])[band_idx] for k in names])
        meas_b = np.stack([np.abs(np.asarray(measured.channels[k]))[band_idx] for k in names])
        if model_error > 0:  # per real component, as the noise: |line| error / sqrt 2
            sig = np.sqrt(sig**2 + 0.5 * (model_error * meas_b) ** 2)
        sigma = jnp.asarray(sig)
        if not measured.is_complex:
            ref = (rice_reference(meas_b, sig) if measured.welch is None
                   else gamma_reference(meas_b, sig, effective_averages_of(measured)))  # fmt: skip
            rice = tuple(jnp.asarray(x) for x in ref)
    pb = Problem(
        model=model,
        template=tuple(template),
        measured=tuple(jnp.asarray(np.asarray(measured.channels[k], dtype)) for k in names),
        scale=jnp.asarray([np.max(np.abs(measured.channels[k])[mask]) for k in names], float),
        broad_scale=jnp.asarray(
            [np.max(np.abs(measured.channels[k])[int(MIN_LINE_BINS) :]) for k in names], float
        ),
        band=jnp.asarray(band_idx),
        broadband_weight=jnp.asarray(float(broadband_weight)),
        unknowns=tuple(fitted),
        names=names,
        is_complex=bool(measured.is_complex),
        misfit=amplitude,
        n=n,
        n_bins=len(f),
        rate=float(rate),
        transient=float(transient),
        rtol=float(rtol),
        atol=float(atol),
        method=method,
        # Raises by name where the linearisation does not apply (cage-angle dependence).
        linear=_linearised(model, method) if linear is None or method == "time" else linear,
        sigma=sigma,
        rice=rice,
        keep=keep,
        averages=measured.averages,
        hop=measured.hop or 0,
        k_eff=effective_averages_of(measured),
    )
    if np.any(np.asarray(pb.scale) <= 0):
        raise ValueError("a measured channel is zero in every band of the unknowns' lines")
    return pb


def is_amplitude(unknowns) -> np.ndarray:
    """Parameters fitted as logarithms: amplitudes, and the nuisances (speed factor, gains)."""
    return np.array([u.kind in ("amplitude", "speed", "damping", "preload", "gain")
                     for u in unknowns])  # fmt: skip


def to_values(theta, unknowns):
    """Physical values from the parameters: exp of log amplitudes, phases as they are."""
    return jnp.where(jnp.asarray(is_amplitude(unknowns)), jnp.exp(theta), theta)


def to_theta(values, unknowns) -> np.ndarray:
    amp = is_amplitude(unknowns)
    return np.where(amp, np.log(np.where(amp, values, 1.0)), values)


def model_spectra(theta, pb: Problem, adjoint):
    """Model spectra on the measured grid and a flag: True where the simulation succeeded.

    With `pb.method == "linear"` the record is synthesised from the first-order lines at the
    record's sample times (the same times and phases as the time solve's record after its
    transient) and goes through the same spectrum as a simulated one; it has no start-up
    transient and none of the second-order lines (Tables 4-5)."""
    w, nu = _at(theta, pb)
    damping, gains = nu.get("damping"), nu["gains"]
    if pb.method in ("linear", "spectral"):
        resp = _lines(pb, w, nu)  # no check inside the fit's loop: checked at the end
        if pb.averages > 1:  # a Welch spectrum, from the lines (its cost is the segment's)
            amps = with_stations(resp.channels(), pb.names)
            amps = {k: amps[k] for k in pb.names}
            mags = line_welch(resp.frequencies, amps, pb.transient, pb.rate, pb.n, pb.hop,
                              pb.averages, pb.n_bins)  # fmt: skip
            return tuple(_gained(gains, k, mags[k]) for k in pb.names), resp.success
        ts = pb.transient + jnp.arange(pb.n, dtype=float) / pb.rate
        ch = with_stations(resp.signals(ts), pb.names)
        spectra = tuple(_gained(gains, k, _spectrum_jnp(ch[k])[: pb.n_bins]) for k in pb.names)
        return spectra, resp.success
    samples = pb.n if pb.averages == 1 else record_samples(pb.n, pb.averages, pb.hop)
    res = simulate(
        pb.model if damping is None else scale_damping(pb.model, damping),
        w,
        duration=samples / pb.rate,
        transient=pb.transient,
        sample_rate=pb.rate,
        rtol=pb.rtol,
        atol=pb.atol,
        throw=False,
        adjoint=adjoint,
    )
    ch = with_stations(res.channels(), pb.names)
    if pb.averages > 1:
        spectrum = lambda x: welch_core(x, pb.n, pb.hop, pb.averages)  # noqa: E731
    else:
        spectrum = _spectrum_jnp
    spectra = tuple(_gained(gains, k, spectrum(ch[k])[: pb.n_bins]) for k in pb.names)
    return spectra, jnp.all(res.success)


def _at(theta, pb):
    """The waviness and the nuisances' values at `theta`."""
    values = to_values(theta, pb.unknowns)
    return set_values(pb.template, pb.unknowns, values), nuisance_values(pb.unknowns, values)


def _lines(pb, w, nu):
    """The engine's (or first-order) lines at the nuisances' preload, speed and damping."""
    lin = pb.linear
    if "preload" in nu:
        lin = with_preload(lin, nu["preload"], pb.preload_slope)
    if "speed" in nu:
        lin = scale_speed(lin, nu["speed"], pb.speed_exponents)
    damping = nu.get("damping")
    return response(lin if damping is None else scale_damping(lin, damping), w)


def segment_spectra(theta, pb: Problem, segments: int) -> np.ndarray:
    """The model's complex spectra of the first `segments` Welch segments at the band bins,
    `(channels, segments, band bins)`, gains applied: what the Welch sandwich draws noise
    around (`welch.welch_sandwich`)."""
    w, nu = _at(jnp.asarray(theta), pb)
    band = np.asarray(pb.band)
    if pb.method in ("linear", "spectral"):
        resp = _lines(pb, w, nu)
        amps = with_stations(resp.channels(), pb.names)
        x = line_segments(resp.frequencies, {k: amps[k] for k in pb.names}, pb.transient,
                          pb.rate, pb.n, pb.hop, segments, band)  # fmt: skip
    else:
        damping = nu.get("damping")
        res = simulate(pb.model if damping is None else scale_damping(pb.model, damping), w,
                       duration=record_samples(pb.n, segments, pb.hop) / pb.rate,
                       transient=pb.transient, sample_rate=pb.rate, rtol=pb.rtol, atol=pb.atol,
                       throw=False)  # fmt: skip
        ch = with_stations(res.channels(), pb.names)
        idx = pb.hop * np.arange(segments)[:, None] + np.arange(pb.n)[None, :]
        x = {k: _spectrum_jnp(jnp.asarray(ch[k])[idx])[:, band] for k in pb.names}
    return np.stack([np.asarray(_gained(nu["gains"], k, x[k])) for k in pb.names])


def _gained(gains, name, spectrum):
    """The model spectrum of channel `name` times its fitted gain (1 where none is fitted)."""
    g = gains.get(name)
    return spectrum if g is None else g.astype(spectrum.dtype) * spectrum


def residual_parts(spectra, pb: Problem):
    """Band residuals (the noise model: log amplitude, or real and imaginary parts, normalised
    by the channel's largest band amplitude) and broadband residuals (linear amplitude,
    normalised by the channel's largest amplitude, so that a strong line of a known component
    elsewhere in the spectrum does not swamp the bands)."""
    band, broad = [], []
    for i, (s, m) in enumerate(zip(spectra, pb.measured)):
        sc = pb.scale[i]
        if pb.misfit == "likelihood":
            sig = pb.sigma[i]
            if pb.is_complex:
                r = (s[pb.band] - m[pb.band]) / sig.astype(s.dtype)
                band += [jnp.real(r), jnp.imag(r)]
            else:
                a_ref, g_ref, c_ref = (x[i] for x in pb.rice)
                a, mb = jnp.abs(s[pb.band]), jnp.abs(m[pb.band])
                if pb.averages > 1:  # the averaged power's Gamma
                    g = gamma_nll(a, mb, sig, pb.k_eff)
                    band.append(deviance_residual(g, a, sig, a_ref, g_ref, c_ref))
                else:
                    band.append(rice_residual(a, mb, sig, a_ref, g_ref, c_ref))
        elif pb.is_complex:
            r = (s - m) / sc.astype(s.dtype)
            band += [jnp.real(r)[pb.band], jnp.imag(r)[pb.band]]
        elif pb.log_amplitude:
            r = jnp.log(jnp.abs(s) / sc + FLOOR) - jnp.log(jnp.abs(m) / sc + FLOOR)
            band.append(r[pb.band])
        else:
            band.append(((jnp.abs(s) - jnp.abs(m)) / sc)[pb.band])
        b = (jnp.abs(s) - jnp.abs(m)) / pb.broad_scale[i]
        broad.append(b if pb.keep is None else b * pb.keep)
    return jnp.concatenate(band), jnp.concatenate(broad)


def residual_vector(spectra, pb, theta):
    """Band residuals, weighted broadband residuals, and the nuisances' prior residuals."""
    b, r = residual_parts(spectra, pb)
    return jnp.concatenate([b, jnp.sqrt(pb.broadband_weight) * r, prior_residuals(pb, theta)])


def prior_residuals(pb, theta):
    """The nuisances' Gaussian priors on their logarithms, `(theta - mean) / sigma` (empty
    without nuisances)."""
    if not pb.prior_index:
        return jnp.zeros(0)
    idx = jnp.asarray(pb.prior_index)
    return (theta[idx] - pb.prior_mean) / pb.prior_sigma


def loss_of(r, ok, pb):
    """0.5 * (|band residuals|^2 + w |broadband residuals|^2) / (number of band residuals)
    from the residual vector `r`; +inf where the simulation failed (so a step is refused)."""
    return jnp.where(ok, 0.5 * jnp.sum(r**2) / pb.band_size, jnp.inf)


def loss(theta, pb):
    """The loss at one point, with the model spectra and the success flag as aux."""
    spectra, ok = model_spectra(theta, pb, None)
    return loss_of(residual_vector(spectra, pb, theta), ok, pb), (spectra, ok)


@eqx.filter_jit
def values_and_grads(thetas, pb):
    """Losses, (model spectra, success flags) and gradients (reverse mode through Diffrax and
    the implicit ball equilibria) for a batch of starts, in one compiled program."""
    (vals, aux), grads = jax.vmap(jax.value_and_grad(loss, has_aux=True), in_axes=(0, None))(
        thetas, pb
    )
    return vals, grads, aux


@eqx.filter_jit
def forward(thetas, pb):
    """Losses and model spectra for a batch of points (no derivatives)."""
    vals, (spectra, _) = jax.vmap(loss, in_axes=(0, None))(thetas, pb)
    return vals, spectra


@eqx.filter_jit
def jacobians(thetas, pb):
    """Residual vectors, their Jacobians (forward mode: Diffrax `ForwardMode`, one tangent
    per unknown), the model spectra, the losses, and the Jacobians of the model's band spectra
    (complex, `(channels, band bins, unknowns)`), for a batch of points."""

    def one(theta):
        def r(t):
            spectra, ok = model_spectra(t, pb, diffrax.ForwardMode())
            vec = residual_vector(spectra, pb, t)
            sb = jnp.stack([s[pb.band] for s in spectra])
            return (vec, jnp.stack([jnp.real(sb), jnp.imag(sb)])), (vec, spectra, ok)

        (jac, jac_sb), (vec, spectra, ok) = jax.jacfwd(r, has_aux=True)(theta)
        return vec, jac, spectra, loss_of(vec, ok, pb), jax.lax.complex(jac_sb[0], jac_sb[1])

    return jax.vmap(one)(thetas)


def level_ratio(spectra, pb: Problem) -> np.ndarray:
    """Per channel: the model's strongest band amplitude over the measured one (concrete
    spectra of one point). Far from 1 at a plausible start means wrong units or scale."""
    idx = np.asarray(pb.band)
    out = []
    for i, (s, sc) in enumerate(zip(spectra, np.asarray(pb.scale))):
        top = float(np.max(np.abs(np.asarray(s))[idx]))
        if pb.sigma is not None:  # lines under the noise floor: compared with the floor
            fl = 3.0 * float(np.max(np.asarray(pb.sigma[i])))
            top, sc = max(top, fl), max(float(sc), fl)
        out.append(top / float(sc))
    return np.array(out)
