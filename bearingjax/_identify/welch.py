"""Long records: Welch (RMS-averaged) spectra, the model's Welch spectrum from its lines, and
the likelihood of an averaged power.

A record of seconds is analysed as `K` Hann segments of `n` samples, `hop` samples apart; the
spectrum is `sqrt(mean_s |X_s|^2)` on the segment's grid (an analyser's "RMS averaging"), with
the library's one spectrum definition per segment (`spectrum_core`: Hann, mean removed, a
sinusoid of amplitude `A` reads `A`).

**The model's Welch spectrum.** The steady state is a sum of lines `Re(A_l e^{i w_l t})`, so a
segment starting at `t_s` reads `X_s(q) = sum_j b_j(q) e^{i nu_j t_s}` over the signed lines
`nu_j = +-w_l` (amplitudes `A_l / 2`, `conj(A_l) / 2`), with `b_j(q)` the segment's spectrum of
`e^{i nu_j t}` (window, mean removal and scaling exact: one FFT per line, independent of the
record's length). The average over the segments is then exact in either of two forms, the
cheaper chosen from the shapes: `K` segment spectra (`bins x lines x K`), or the pair form
`sum_jj' b_j conj(b_j') D(nu_j - nu_j')` with the closed-form segment average
`D(d) = (1/K) sum_s e^{i d s hop dt}` (`bins x lines^2`, whatever the record's length). Two
lines closer than the record's resolution beat in it exactly as they do in the measurement;
lines an exact multiple of `1 / (hop dt)` apart stay coherent from segment to segment (`D = 1`),
which an incoherent sum of line powers would miss.

**The likelihood.** Over a line whose segments read `mu_s`, the averaged power `P` of complex
Gaussian noise (`sigma` per real part) has the mean `E = a^2 + 2 sigma^2` (`a^2 = mean |mu_s|^2`,
the model's Welch power) and, for independent segments, the variance `V = 4 sigma^2 (a^2 +
sigma^2) / K` (a non-central chi-square of `2K` degrees of freedom). bearingjax uses the Gamma
density with that mean and variance: exact for noise alone (`a = 0`: the chi-square itself),
and with the non-central's information `K / sigma^2` on `a` at high SNR (a Gamma of fixed
shape `K` would give `4 K / a^2` there, far too little). Overlapping segments are correlated
(Hann at 50 %: 0.17 in amplitude, 0.028 in power): `K` becomes the effective number
`K / (1 + 2 sum_j (1 - j/K) rho_j^2)` (`rho_j` the window's overlap correlation at lag `j`).
The residual is the signed deviance about the bin's own maximum-likelihood amplitude, as for
Rice (`noise.py`), and the standard errors come from the same sandwich, drawn from overlapping
segments of white noise around the model's own complex segment spectra: the lines' phases from
bin to bin and from segment to segment set the correlation of the line-noise cross terms (a
line drawn on the bin's own phases gave errors 25 % narrow: 86 % coverage for a nominal 95).
The Gamma's own information alone is 30 % narrow for 50 % overlap. Records of more than
`DRAWN_SEGMENTS` segments draw that many and scale by the effective numbers of segments.
"""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.special

from .._checks import safe_sqrt
from .._spectrum import _bin_scale, spectrum_core

# Draws of the Welch sandwich (each a record of white noise: fewer than for one record), and
# the most segments a draw has: a longer record's information and score covariance are those
# of this many, scaled by the ratio of the effective numbers of segments (both add over
# independent segments), so that the sandwich's cost stops growing with the record
WELCH_DRAWS = 400
DRAWN_SEGMENTS = 48


def welch_layout(n_total: int, segment, overlap: float) -> tuple:
    """`(segment, hop, averages)` of a record of `n_total` samples; refuses, by name, a
    segment that is odd, under 16 samples or longer than the record, and an overlap outside
    0-0.9."""
    if isinstance(segment, bool) or not isinstance(segment, (int, np.integer)):
        raise ValueError(f"segment must be a whole number of samples, got {segment!r}")
    seg = int(segment)
    if seg < 16 or seg % 2:
        raise ValueError(f"segment must be an even number of samples >= 16, got {seg}")
    if seg > n_total:
        raise ValueError(f"segment ({seg} samples) is longer than the record ({n_total})")
    if not 0.0 <= float(overlap) <= 0.9:
        raise ValueError(f"overlap must be in 0..0.9 (a fraction of a segment), got {overlap!r}")
    hop = max(1, int(round(seg * (1.0 - float(overlap)))))
    return seg, hop, 1 + (n_total - seg) // hop


def record_samples(n: int, averages: int, hop: int) -> int:
    """Samples of the record that `averages` segments of `n`, `hop` apart, cover."""
    return (averages - 1) * hop + n


def welch_core(x, segment: int, hop: int, averages: int):
    """`sqrt(mean_s |X_s|^2)` of the segments of `x` (`(..., samples)`): jnp, differentiable."""
    idx = hop * np.arange(averages)[:, None] + np.arange(segment)[None, :]
    z = spectrum_core(jnp.asarray(x)[..., idx])
    return safe_sqrt(jnp.mean(jnp.real(z) ** 2 + jnp.imag(z) ** 2, axis=-2))


def effective_averages(segment: int, hop: int, averages: int) -> float:
    """The number of independent segments the noise of `averages` overlapping Hann segments is
    worth: `K / (1 + 2 sum_j (1 - j/K) rho_j^2)`."""
    w, _ = _bin_scale("hann", segment)
    k = int(averages)
    s = 0.0
    for j in range(1, k):
        d = j * hop
        if d >= segment:
            break
        s += (1.0 - j / k) * (np.sum(w[: segment - d] * w[d:]) / np.sum(w * w)) ** 2
    return float(k / (1.0 + 2.0 * s))


def noise_median(k_eff: float) -> float:
    """Median of an averaged magnitude of noise alone over `sigma` (per real part):
    `sqrt(2 Q / k)`, `Q` the median of a Gamma of shape `k` (`sqrt(2 ln 2)` for one record)."""
    return float(np.sqrt(2.0 * scipy.special.gammaincinv(k_eff, 0.5) / k_eff))


def noise_threshold(k_eff: float, p_false: float) -> float:
    """The averaged magnitude over `sigma` that noise alone exceeds with probability
    `p_false` (`sqrt(2 ln(1 / p))` for one record: Rayleigh)."""
    return float(np.sqrt(2.0 * scipy.special.gammainccinv(k_eff, p_false) / k_eff))


# --- the model's Welch spectrum from its lines ---------------------------------------------
def _line_basis(freqs, t0, rate: float, n: int, bins):
    """The signed lines' angular frequencies `nu` (2L,) and their segment spectra at the bins
    `bins` (an int: the first ones; or indices), times `e^{i nu t0}`: `(2L, bins)`."""
    f = jnp.asarray(freqs, float)
    nu = 2.0 * jnp.pi * jnp.concatenate([f, -f])  # (2L,)
    k = jnp.arange(n, dtype=float) / rate
    e = jnp.exp(jax.lax.complex(jnp.zeros_like(nu[:, None] * k), nu[:, None] * k))
    w, sc = _bin_scale("hann", n)
    e = e - jnp.mean(e, axis=1, keepdims=True)
    v = jnp.fft.fft(e * jnp.asarray(w.astype(complex)), axis=1)[:, : n // 2 + 1]
    idx = np.arange(bins) if isinstance(bins, (int, np.integer)) else np.asarray(bins)
    v = v[:, idx] * jnp.asarray(sc[idx].astype(complex))
    start = jnp.exp(jax.lax.complex(jnp.zeros_like(nu), nu * t0))
    return nu, v * start[:, None]


def _signed(a):
    return 0.5 * jnp.concatenate([a, jnp.conj(a)])


def line_segments(freqs, amps: dict, t0, rate, n, hop, segments, bins) -> dict:
    """The complex spectra `(segments, bins)` of the first `segments` segments of each
    channel's lines (`line_welch`'s arguments; `bins` an int or indices)."""
    nu, v = _line_basis(freqs, t0, rate, n, bins)
    ts = hop / rate * jnp.arange(segments, dtype=float)
    z = jnp.exp(jax.lax.complex(jnp.zeros((nu.shape[0], segments)), nu[:, None] * ts[None, :]))
    return {name: jnp.einsum("jq,js->sq", _signed(a)[:, None] * v, z) for name, a in amps.items()}


def line_welch(freqs, amps: dict, t0, rate: float, n: int, hop: int, averages: int, bins: int):
    """Welch magnitude spectra (`bins` first bins) of the channels `amps` (`{name: (lines,)}`
    complex amplitudes at `freqs` Hz, static part excluded: the mean removal takes it), the
    first segment starting at `t0` (s); exact (module docstring)."""
    if averages <= 2 * jnp.shape(jnp.asarray(freqs))[0]:
        x = line_segments(freqs, amps, t0, rate, n, hop, averages, bins)
        return {k: safe_sqrt(jnp.mean(jnp.real(v) ** 2 + jnp.imag(v) ** 2, axis=0))
                for k, v in x.items()}  # fmt: skip
    nu, v = _line_basis(freqs, t0, rate, n, bins)
    d = _segment_average(nu[:, None] - nu[None, :], hop / rate, averages)
    out = {}
    for name, a in amps.items():
        b = _signed(a)[:, None] * v  # (2L, bins)
        p = jnp.real(jnp.einsum("jq,jk,kq->q", b, d, jnp.conj(b)))
        out[name] = safe_sqrt(jnp.maximum(p, 0.0))
    return out


def _segment_average(d, step, k):
    """`(1/k) sum_{s<k} e^{i d s step}` in closed form (`1` where `e^{i d step} = 1`)."""
    x = 0.5 * d * step
    s = jnp.sin(x)
    small = jnp.abs(s) < 1e-12
    ratio = jnp.where(small, 1.0, jnp.sin(k * x) / (k * jnp.where(small, 1.0, s)))
    ratio = jnp.where(small, jnp.cos(k * x) / jnp.cos(x), ratio)
    phase = (k - 1) * x
    return jax.lax.complex(ratio * jnp.cos(phase), ratio * jnp.sin(phase))


# --- the likelihood of an averaged power ---------------------------------------------------
def gamma_nll(a, m, sigma, k_eff):
    """The negative log Gamma density (mean `a^2 + 2 sigma^2`, the non-central chi-square's
    variance over `k_eff` segments) of a measured averaged magnitude `m` (power `m^2`) over a
    model Welch amplitude `a`, up to terms free of `a`."""
    s2 = sigma**2
    p = jnp.maximum(m * m, 1e-300)
    e = a * a + 2.0 * s2
    v = 4.0 * s2 * (a * a + s2) / k_eff
    k, th = e * e / v, v / e
    return jax.scipy.special.gammaln(k) + k * jnp.log(th) - (k - 1.0) * jnp.log(p) + p / th


def _gx(x, m, sigma, k_eff):
    return gamma_nll(jnp.sqrt(x), m, sigma, k_eff)


_dgx = jax.jit(jnp.vectorize(jax.grad(_gx)))
gamma_grad = jax.jit(jnp.vectorize(jax.grad(gamma_nll)))
gamma_curvature = jax.jit(jnp.vectorize(jax.grad(jax.grad(gamma_nll))))


def gamma_reference(m, sigma, k_eff) -> tuple:
    """Per bin: the maximum-likelihood Welch amplitude `a*` of a measured averaged magnitude
    `m` (0 where the density falls from `a = 0`), `g(a*)` and `g''(a*)` (numpy arrays)."""
    m = np.asarray(m, float)
    sigma = np.broadcast_to(np.asarray(sigma, float), m.shape)
    s2 = sigma**2
    # g is even in a: its slope in x = a^2 at 0+ decides whether a line is seen at all
    lo = np.zeros(m.shape)
    hi = np.maximum(4.0 * m * m, 4.0 * s2)
    for _ in range(8):
        up = np.asarray(_dgx(hi, m, sigma, k_eff)) <= 0
        if not up.any():
            break
        hi = np.where(up, 4.0 * hi, hi)
    x0 = 1e-12 * s2
    seen = np.asarray(_dgx(x0, m, sigma, k_eff)) < 0
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        neg = np.asarray(_dgx(mid, m, sigma, k_eff)) < 0
        lo, hi = np.where(neg, mid, lo), np.where(neg, hi, mid)
    a = np.where(seen, np.sqrt(0.5 * (lo + hi)), 0.0)
    g = np.asarray(gamma_nll(a, m, sigma, k_eff))
    c = np.maximum(np.asarray(gamma_curvature(a, m, sigma, k_eff)), 1e-12 / s2)
    return a, g, c


# --- the noise of a Welch spectrum, for the standard errors -------------------------------
def welch_unit_noise(n, hop, averages, draws, seed, bins) -> np.ndarray:
    """`(draws, averages, len(bins))` segment spectra (library definition) of white noise
    records of `(averages - 1) hop + n` samples, `sigma = 1` per real part, overlapping as the
    record's segments do; drawn in chunks of about 32 MB."""
    rng = np.random.default_rng(seed)
    w, _ = _bin_scale("hann", n)
    sigma_z = np.sqrt(0.5 * (2.0 / w.sum()) ** 2 * np.sum(w**2))
    total = record_samples(n, averages, hop)
    idx = hop * np.arange(averages)[:, None] + np.arange(n)[None, :]
    chunk = max(1, 4_000_000 // (averages * n))
    out = []
    for start in range(0, draws, chunk):
        x = rng.normal(size=(min(chunk, draws - start), total))
        out.append(np.asarray(spectrum_core(x[:, idx]))[..., bins] / sigma_z)
    return np.concatenate(out)


def welch_sandwich(mu, ds, sigma, band, n, hop, averages, k_eff, draws=WELCH_DRAWS, seed=0):
    """`noise.band_sandwich` for a Welch spectrum: the expected information `H`, the score's
    covariance `V` and `H` per channel, at the model's complex segment spectra `mu`
    (`(channels, segments, bins)`: the first `segments` of the record, at the band bins
    `band`), whose Welch magnitudes have the Jacobian `ds` (`(channels, bins, p)`). Each
    draw is a record of white noise over those segments (their overlap's correlation, and the
    lines' own phases from bin to bin and segment to segment, which set the correlation of
    the line-noise cross terms). A record of more segments than `mu` holds (at most
    `DRAWN_SEGMENTS`) is scaled by `k_eff / k_eff(segments)`: information and score covariance
    add over independent segments."""
    C, B, p = ds.shape
    band = np.asarray(band)
    mu = np.asarray(mu)
    drawn = mu.shape[1]
    k_drawn = effective_averages(n, hop, drawn) if drawn < averages else k_eff
    scale = k_eff / k_drawn
    scores = np.zeros((draws, p))
    h_c = np.zeros((C, p, p))
    for c in range(C):
        z = welch_unit_noise(n, hop, drawn, draws, seed + 7919 * c, band)
        a = np.sqrt(np.mean(np.abs(mu[c]) ** 2, axis=0))  # the model's Welch magnitude
        x = mu[c][None] + sigma[c][None, None, :] * z
        m = np.sqrt(np.mean(np.abs(x) ** 2, axis=1))  # (draws, B)
        gp = np.asarray(gamma_grad(a[None, :], m, sigma[c][None, :], k_drawn))
        gpp = np.asarray(gamma_curvature(a[None, :], m, sigma[c][None, :], k_drawn))
        scores += gp @ ds[c]
        h_c[c] = ds[c].T @ (np.mean(gpp, axis=0)[:, None] * ds[c])
    h = h_c.sum(axis=0)
    v = np.cov(scores, rowvar=False).reshape(p, p)
    return scale * h, scale * v, scale * h_c
