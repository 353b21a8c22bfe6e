"""The noise of a measured spectrum: its floor, the lines the model lacks, and the likelihood.

A sensor's noise enters a spectrum as complex Gaussian noise per bin, of variance `2 sigma(f)^2`
(`sigma` per real component), whose level changes slowly with frequency. bearingjax estimates
`sigma(f)` from the record itself and fits by maximum likelihood under the statistics of what is
measured:

- **complex (order-tracked) spectra:** Gaussian; the residual of each bin is `(model -
  measured) / sigma`, real and imaginary parts;
- **magnitude spectra:** Rice. A measured magnitude `m` over a line of amplitude `a` has the
  density `m / sigma^2 exp(-(m^2 + a^2) / (2 sigma^2)) I0(m a / sigma^2)`; its negative log in `a`
  is `g(a) = a^2 / (2 sigma^2) - log I0(m a / sigma^2)`. The residual is the signed deviance
  `sign(a - a*) sqrt(2 (g(a) - g(a*)))`, `a*` the bin's own maximum-likelihood amplitude, so that
  half the sum of squares is the negative log-likelihood (up to a constant) and Gauss-Newton
  works on it unchanged. A bin at the noise floor (`m` below `sqrt(2) sigma`, `a* = 0`) barely
  depends on a line under it: a channel that holds only noise cannot move the fit.

Adjacent bins of a Hann-windowed spectrum are correlated (the complex correlation of white noise
is -2/3 at one bin, 1/6 at two), so the information of a line is not the sum over its bins: the
standard errors come from a sandwich of the expected information and the covariance of the score,
both evaluated by drawing the noise the spectrum definition makes (white noise through the same
window) around the fitted model (`sandwich`). It holds at any SNR.

The floor (`estimate_noise`) is a running median of the bins away from every line the waviness
predicts (Tables 3-5, sidebands, the shaft frequency) and from the declared exclusions
([`bearingjax.Exclusions`][]), over the Rayleigh median `sigma sqrt(2 ln 2)`, interpolated
between blocks of bins. Strong measured lines that no predicted line explains are detected
(a false alarm rate of 1e-3 per spectrum), reported, and left out of the floor and of the
broadband term; declared exclusions are also left out of the bands.
"""

from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from .._frequencies import candidate_lines, line_contexts

# sigma from the median magnitude of complex Gaussian noise (Rayleigh)
RAYLEIGH_MEDIAN = float(np.sqrt(2.0 * np.log(2.0)))
# Bins kept clear of each predicted line when estimating the floor (Hann main lobe: +-2 bins).
CLEARANCE_BINS = 3.0
# Bins per block of the running median (fewer away bins than 2 blocks: one global median).
BLOCK_BINS = 48
# False alarms per spectrum of the detection of lines the model lacks.
FALSE_ALARMS = 1e-3
MIN_FLOOR_BINS = 8


@dataclass(frozen=True)
class Exclusions:
    """Lines the model has no term for, left out of the fit (bands, broadband term and noise
    floor) in a band of +-`width_bins` bins, widened for a strong line until its Hann leakage
    is under 0.3 times the noise floor:

    - `shaft_orders`: orders of the shaft frequency (1x unbalance, 2x misalignment, ...);
    - `mains`: the mains frequency (50 or 60 Hz) with `mains_harmonics` harmonics (1x, 2x, ...);
    - `frequencies`: any list (Hz), e.g. structural resonances of the rig;
    - `detect`: also find strong measured lines that no predicted line explains (away from
      every line of Tables 3-5, their sidebands and the shaft frequency), report them and leave
      their bins out of the floor and the broadband term.
    """

    shaft_orders: tuple = ()
    mains: float | None = None
    mains_harmonics: int = 10
    frequencies: tuple = ()
    width_bins: float = 2.0
    detect: bool = True

    def __post_init__(self):
        object.__setattr__(self, "shaft_orders", tuple(float(k) for k in self.shaft_orders))
        object.__setattr__(self, "frequencies", tuple(float(x) for x in self.frequencies))
        if any(k <= 0 for k in self.shaft_orders):
            raise ValueError(f"Exclusions: shaft_orders must be > 0, got {self.shaft_orders}")
        if self.mains is not None and not (np.isfinite(self.mains) and self.mains > 0):
            raise ValueError(f"Exclusions: mains must be a frequency > 0 Hz, got {self.mains!r}")
        if self.mains_harmonics < 1:
            raise ValueError(
                f"Exclusions: mains_harmonics must be >= 1, got {self.mains_harmonics}"
            )
        if any(not np.isfinite(x) or x <= 0 for x in self.frequencies):
            raise ValueError(f"Exclusions: frequencies must be > 0 Hz, got {self.frequencies}")
        if not self.width_bins > 0:
            raise ValueError(f"Exclusions: width_bins must be > 0, got {self.width_bins}")

    def declared(self, model) -> np.ndarray:
        """The declared frequencies (Hz) for `model` (its shaft frequency)."""
        fs = float(line_contexts(model)[0].shaft_frequency) if self.shaft_orders else 0.0
        out = [k * fs for k in self.shaft_orders] + list(self.frequencies)
        if self.mains is not None:
            out += [self.mains * h for h in range(1, self.mains_harmonics + 1)]
        return np.asarray(out, float)


@dataclass
class NoiseFloor:
    """The noise of a measured spectrum ([`bearingjax.estimate_noise`][]).

    - `frequencies`: the grid; `sigma`: `{channel: sigma(f)}` per real component (a bin of
      noise alone has `E|X|^2 = 2 sigma^2`, median `|X| = 1.18 sigma`);
    - `floor_bins`: bool mask of the bins the floor was estimated from;
    - `excluded`: bool mask of the bins left out of the fit (declared and detected lines);
    - `lines`: the detected lines the model lacks, `(frequency, channel, level / sigma)`;
    - `declared`: the declared exclusion frequencies (Hz).
    """

    frequencies: np.ndarray
    sigma: dict
    floor_bins: np.ndarray
    excluded: np.ndarray
    lines: list = field(default_factory=list)
    declared: np.ndarray = field(default_factory=lambda: np.zeros(0))
    given: bool = False

    def table(self) -> str:
        rows = [f"noise floor ({'given' if self.given else 'estimated'}, sigma per real part):"]
        for k, s in self.sigma.items():
            rows.append(f"  {k:8s} {np.min(s):.3e} .. {np.max(s):.3e}")
        for fl, ch, snr in self.lines:
            rows.append(f"  unmodelled line {fl:9.2f} Hz in {ch}: {snr:.0f} x sigma, left out")
        return "\n".join(rows)


def effective_averages_of(measured) -> float:
    """The independent segments a measured spectrum's noise is worth (1 for one record)."""
    if measured.welch is None:
        return 1.0
    from .welch import effective_averages

    # the segment's samples: from the sample rate, else a grid that reaches Nyquist
    n = measured.n_samples if measured.sample_rate else 2 * (len(measured.frequencies) - 1)
    return effective_averages(n, measured.hop, measured.averages)


def median_factor(measured) -> float:
    """Median magnitude of noise alone over `sigma`: Rayleigh's `sqrt(2 ln 2)` for one record,
    the Gamma's for a Welch spectrum (`welch.noise_median`)."""
    if measured.welch is None:
        return RAYLEIGH_MEDIAN
    from .welch import noise_median

    return noise_median(effective_averages_of(measured))


def _running_floor(mag, use, block, median=RAYLEIGH_MEDIAN) -> np.ndarray:
    """sigma(f) from the median of `mag[use]` in blocks of `block` used bins, interpolated
    (in log) between block centres; one global median where there are too few. `median`:
    the noise's median magnitude over sigma."""
    idx = np.nonzero(use)[0]
    n = mag.size
    if idx.size < 2 * block:
        return np.full(n, np.median(mag[idx]) / median)
    nb = idx.size // block
    centres, meds = [], []
    for b in range(nb):
        sl = idx[b * idx.size // nb : (b + 1) * idx.size // nb]
        centres.append(np.mean(sl))
        meds.append(np.median(mag[sl]))
    meds = np.maximum(np.asarray(meds), 1e-300)
    return np.exp(np.interp(np.arange(n), centres, np.log(meds))) / median


def leakage_bins(level, width_bins, limit=0.3, most=40.0) -> float:
    """Half-width (bins) around a line `level` times the noise sigma outside which its Hann
    leakage (sidelobe envelope `1 / (pi d (d^2 - 1))` of the peak) stays under `limit` sigma:
    at least `width_bins`, at most `most`."""
    d = max(float(width_bins), 1.5)
    while d < most and level / (np.pi * d * (d * d - 1.0)) > limit:
        d += 0.5
    return d


def _near(f, freqs, width) -> np.ndarray:
    mask = np.zeros(f.shape, bool)
    for x in np.asarray(freqs).reshape(-1):
        mask |= np.abs(f - x) <= width
    return mask


def estimate_noise(measured, model, waviness, exclusions=None, noise_floor=None, low_bins=4.0):
    """The noise floor `sigma(f)` of each channel of `measured`, and the lines it holds that the
    model lacks.

    **Arguments:** `measured` ([`bearingjax.MeasuredSpectrum`][]), `model`, `waviness` (the
    predicted lines are those of its non-zero components), `exclusions`
    ([`bearingjax.Exclusions`][], default: detection only), `noise_floor`: given instead of
    estimated, `{channel: sigma}` (a number, or one value per bin), `low_bins`: the lowest bins
    (drift and the removed mean) are not used.

    **Returns:** [`bearingjax.NoiseFloor`][]. **Raises:** ValueError when fewer than 8 bins lie
    away from every line (give `noise_floor=`), or a given floor is not > 0 and finite.
    """
    exclusions = Exclusions() if exclusions is None else exclusions
    f = np.asarray(measured.frequencies, float)
    df = float(measured.resolution)
    declared = exclusions.declared(model)
    excluded = _near(f, declared, exclusions.width_bins * df)
    if noise_floor is None and declared.size:
        # a strong declared line leaks further than its main lobe: widen its band until the
        # leakage is under the floor (a first floor with the narrow bands)
        rough = np.zeros(f.shape)
        use = (f > low_bins * df) & ~excluded
        for k, v in measured.channels.items():
            mag = np.abs(np.asarray(v))
            s0 = np.median(mag[use]) / median_factor(measured) if use.any() else 0.0
            rough = np.maximum(rough, mag / max(s0, 1e-300))
        for x in declared:
            i = np.abs(f - x) <= 1.5 * df
            if i.any():
                w = leakage_bins(float(np.max(rough[i])), exclusions.width_bins)
                excluded |= np.abs(f - x) <= w * df
    if noise_floor is not None:
        sigma = {}
        for k in measured.channels:
            if k not in noise_floor:
                raise ValueError(f"noise_floor: no value for channel {k!r}")
            s = np.broadcast_to(np.asarray(noise_floor[k], float), f.shape).copy()
            if not np.all(np.isfinite(s)) or np.any(s <= 0):
                raise ValueError(f"noise_floor[{k!r}] must be finite and > 0")
            sigma[k] = s
        return NoiseFloor(f, sigma, np.zeros(f.shape, bool), excluded, [], declared, True)
    away = (f > low_bins * df) & ~excluded
    for ln in candidate_lines(model, waviness).lines:
        away &= np.abs(f - ln.frequency) > CLEARANCE_BINS * df
    if away.sum() < MIN_FLOOR_BINS:
        raise ValueError(
            f"cannot estimate the noise floor: only {int(away.sum())} bins lie away from the "
            "predicted lines (need 8); give identify(..., noise_floor={channel: sigma})"
        )
    sigma, lines = {}, []
    med = median_factor(measured)
    if measured.welch is None:
        thresh = np.sqrt(2.0 * np.log(max(away.sum(), 2) / FALSE_ALARMS))
    else:  # an averaged magnitude: the Gamma's tail, far shorter than Rayleigh's
        from .welch import noise_threshold

        k_eff = effective_averages_of(measured)
        thresh = noise_threshold(k_eff, FALSE_ALARMS / max(away.sum(), 2))
    for k, v in measured.channels.items():
        mag = np.abs(np.asarray(v))
        use = away.copy()
        s = _running_floor(mag, use, BLOCK_BINS, med)
        if exclusions.detect:
            for _ in range(3):  # strong unmodelled lines raise the median a little: iterate
                hot = use & (mag > thresh * s)
                if not hot.any():
                    break
                # the line's main lobe and leakage, not only its peak bin
                grow = np.zeros(f.shape, bool)
                for i in np.nonzero(hot)[0]:
                    w = leakage_bins(mag[i] / s[i], exclusions.width_bins)
                    grow |= np.abs(f - f[i]) <= w * df
                grow &= use
                use &= ~grow
                s = _running_floor(mag, use, BLOCK_BINS, med)
            lost = away & ~use
            # one entry per contiguous run of left-out bins: its strongest bin
            runs = np.split(
                np.nonzero(lost)[0], np.nonzero(np.diff(np.nonzero(lost)[0]) > 1)[0] + 1
            )
            for r in runs:
                if r.size:
                    i = r[np.argmax(mag[r] / s[r])]
                    lines.append((float(f[i]), k, float(mag[i] / s[i])))
            excluded |= lost
        sigma[k] = s
    return NoiseFloor(f, sigma, away & ~excluded, excluded, lines, declared)


# --- Rice statistics of a magnitude bin ---------------------------------------------------
def rice_nll(a, m, sigma):
    """`g(a) = a^2 / (2 sigma^2) - log I0(m a / sigma^2)`: the negative log Rice density of a
    measured magnitude `m` over a line of amplitude `a`, up to terms free of `a`; written as
    `(a - m)^2 / (2 sigma^2) - log i0e(m a / sigma^2)` (the same up to `m^2 / 2 sigma^2`), which
    does not cancel at high SNR, where both terms of the first form grow as `(m / sigma)^2`."""
    return 0.5 * ((a - m) / sigma) ** 2 - jnp.log(jax.scipy.special.i0e(m * a / sigma**2))


def _ratio_i1_i0(x):
    return jax.scipy.special.i1e(x) / jax.scipy.special.i0e(x)


@jax.jit
def _ml_amplitude(m, sigma):
    # a = m A(m a / sigma^2): a contraction from a = m (400 steps reach 1e-12 but for m within
    # a few percent of sqrt(2) sigma, where a* -> 0 and the ML amplitude hardly matters)
    return jax.lax.fori_loop(0, 400, lambda i, a: m * _ratio_i1_i0(m * a / sigma**2), m)


def rice_grad(a, m, sigma):
    """`g'(a)` (numpy or jnp arrays)."""
    return a / sigma**2 - (m / sigma**2) * _ratio_i1_i0(m * a / sigma**2)


def rice_curvature(a, m, sigma):
    """`g''(a) = 1/sigma^2 - (m/sigma^2)^2 A'(x)`, `A = I1/I0`, `A'(x) = 1 - A/x - A^2`."""
    x = m * a / sigma**2
    r = _ratio_i1_i0(x)
    safe = jnp.where(x > 1e-8, x, 1.0)
    dA = jnp.where(x > 1e-8, 1.0 - r / safe - r**2, 0.5)
    return 1.0 / sigma**2 - (m / sigma**2) ** 2 * dA


def rice_reference(m, sigma) -> tuple:
    """Per bin: the maximum-likelihood amplitude `a*` of a measured magnitude `m` (0 where
    `m <= sqrt(2) sigma`), `g(a*)` and `g''(a*)` (numpy arrays)."""
    m = np.asarray(m, float)
    sigma = np.asarray(sigma, float)
    a = np.asarray(_ml_amplitude(m, sigma))
    a = np.where(m > np.sqrt(2.0) * sigma, a, 0.0)
    g = np.asarray(rice_nll(a, m, sigma))
    c = np.maximum(np.asarray(rice_curvature(a, m, sigma)), 1e-12 / sigma**2)
    return a, g, c


def rice_residual(a, m, sigma, a_ref, g_ref, c_ref):
    """The signed deviance residual `sign(a - a*) sqrt(2 (g(a) - g(a*)))`, smooth at `a = a*`
    (where it is `(a - a*) sqrt(g''(a*))`)."""
    return deviance_residual(rice_nll(a, m, sigma), a, sigma, a_ref, g_ref, c_ref)


def deviance_residual(g, a, sigma, a_ref, g_ref, c_ref):
    """`sign(a - a*) sqrt(2 (g - g(a*)))` of a negative log-likelihood value `g` at `a`."""
    d = a - a_ref
    small = jnp.abs(d) < 1e-6 * sigma
    ds = jnp.where(small, 1.0, d)
    q = jnp.where(small, c_ref, 2.0 * (g - g_ref) / ds**2)
    # (q >= 0 up to round-off; the floor keeps the derivative of the root finite)
    return d * jnp.sqrt(jnp.maximum(q, 1e-12 * c_ref))


# --- the noise a spectrum definition makes, for the standard errors -----------------------
def unit_noise(n_samples, draws, seed=0, bins=None) -> np.ndarray:
    """`draws` spectra of white Gaussian noise through the library's spectrum definition
    (Hann, mean removed), scaled to `sigma = 1` per real component: shape `(draws, bins)`,
    complex, with the window's bin-to-bin correlation; only the bins `bins` (indices, default
    all). Drawn in chunks of about 32 MB, so that long records do not fill the memory."""
    from .measured import _spectrum_jnp

    rng = np.random.default_rng(seed)
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n_samples) / n_samples)
    # E|z_k|^2 of unit white noise: (2 / sum w)^2 sum w^2, i.e. 2 sigma_z^2
    sigma_z = np.sqrt(0.5 * (2.0 / w.sum()) ** 2 * np.sum(w**2))
    idx = slice(None) if bins is None else np.asarray(bins)
    chunk = max(1, 4_000_000 // n_samples)
    out = []
    for start in range(0, draws, chunk):
        x = rng.normal(size=(min(chunk, draws - start), n_samples))
        out.append(np.asarray(_spectrum_jnp(x))[:, idx] / sigma_z)
    return np.concatenate(out)


def band_sandwich(s, ds, sigma, band, is_complex, n_samples, draws=1000, seed=0):
    """The expected information `H`, the covariance `V` of the score and `H` per channel, of
    the likelihood at the model's band spectra `s` (complex, `(channels, bins)`) with Jacobian
    `ds` (`(channels, bins, p)`) and noise `sigma` (`(channels, bins)`); `band`: the bins'
    indices in the spectrum of an `n_samples` record. Both by drawing the noise the spectrum
    definition makes around `s` (independent per channel, the window's correlation between
    bins): `H^-1 V H^-1` is the covariance of the estimate (`V = H` for independent bins)."""
    C, B, p = ds.shape
    z = unit_noise(n_samples, draws * C, seed, band).reshape(C, draws, B)
    scores = np.zeros((draws, p))
    h_c = np.zeros((C, p, p))
    for c in range(C):
        noise = sigma[c][None, :] * z[c]
        if is_complex:
            # NLL = |s - m|^2 / (2 sigma^2): score = Re(conj(s - m) ds) / sigma^2
            u = np.conj(-noise) / sigma[c] ** 2  # (draws, bins)
            scores += np.real(u @ ds[c])
            w = 1.0 / sigma[c] ** 2
            h_c[c] = np.real(np.conj(ds[c]).T @ (w[:, None] * ds[c]))
        else:
            a = np.abs(s[c])
            da = np.real(np.conj(s[c])[:, None] * ds[c]) / np.maximum(a, 1e-300)[:, None]
            m = np.abs(s[c][None, :] + noise)
            gp = np.asarray(rice_grad(a[None, :], m, sigma[c][None, :]))
            gpp = np.asarray(rice_curvature(a[None, :], m, sigma[c][None, :]))
            scores += gp @ da
            h_c[c] = da.T @ (np.mean(gpp, axis=0)[:, None] * da)
    h = h_c.sum(axis=0)
    v = np.cov(scores, rowvar=False).reshape(p, p)
    return h, v, h_c


__all__ = ["Exclusions", "NoiseFloor", "estimate_noise"]
