"""Spectra of simulated (or measured) signals: the one spectrum definition (jnp, jit/vmap/grad),
the true amplitude and frequency of a line between bins, and band levels (ISO 15242).

A sinusoid `A cos(2 pi f t + phi)` sampled `n` times at `dt` reads, at bin `q`,

    S[q] = A e^{i phi} g(q - b) + A e^{-i phi} g(q + b),      b = f n dt (bins),

with `g(nu) = W(2 pi nu / n) / W(0)` the window's normalised transform (its "kernel"). The bin
value `|S[m]|` at the bin nearest `b` reads `A |g(m - b)|`: up to 15 % low for Hann and 36 %
for a rectangular window when the line lies half-way between bins (scalloping). Fitting this
model to the three bins around a peak gives `A` and `b` whatever the window.
"""

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._checks import concrete_array, safe_sqrt

WINDOWS = ("hann", "flattop", "rect")

# Symmetric cosine-sum windows w[k] = sum_j (-1)^j a_j cos(2 pi j k / (n - 1)), k = 0..n-1.
_COSINE_SUM = {
    "hann": (0.5, 0.5),
    "flattop": (0.21557895, 0.41663158, 0.277263158, 0.083578947, 0.006947368),
    "rect": (1.0,),
}


def _require_window(window):
    if window not in _COSINE_SUM:
        raise ValueError(f"window must be one of {WINDOWS}, got {window!r}")


def window_function(window: str, n: int) -> np.ndarray:
    """The (symmetric) window of `n` samples: `"hann"` (`np.hanning`), `"flattop"`
    (five-term, accurate amplitudes between bins) or `"rect"`."""
    _require_window(window)
    if window == "hann":
        return np.hanning(n)
    k = np.arange(n) / (n - 1)
    a = _COSINE_SUM[window]
    return sum((-1) ** j * a[j] * np.cos(2 * np.pi * j * k) for j in range(len(a)))


def equivalent_noise_bandwidth(window: str, n: int) -> float:
    """Equivalent noise bandwidth of the window in bins, `n sum(w^2) / sum(w)^2` (1 for
    `"rect"`, about 1.5 for `"hann"`, 3.77 for `"flattop"`)."""
    w = window_function(window, n)
    return float(n * np.sum(w * w) / np.sum(w) ** 2)


def _bin_scale(window, n):
    """One-sided scaling: `2/sum(w)`, but `1/sum(w)` at 0 Hz and (even n) at Nyquist."""
    w = window_function(window, n)
    s = np.full(n // 2 + 1, 2.0 / np.sum(w))
    s[0] /= 2.0
    if n % 2 == 0:
        s[-1] /= 2.0
    return w, s


def spectrum_core(signal, window: str = "hann", remove_mean: bool = True) -> jax.Array:
    """One-sided complex spectrum: the library's one spectrum definition.

    **Arguments:**

    - `signal`: real samples, shape `(..., n)` (any leading batch axes), `n >= 4`.
    - `window`: `"hann"` (default), `"flattop"` or `"rect"` (static).
    - `remove_mean`: subtract each signal's mean first (static).

    **Returns:** complex array `(..., n // 2 + 1)` on the grid `k / (n dt)`: `rfft(x w)`
    times `2 / sum(w)` (`1 / sum(w)` at 0 Hz and, for even `n`, at Nyquist), so that a
    sinusoid of amplitude `A` on a bin reads `|S| = A` there (a constant `c` reads `c` at
    0 Hz). Differentiable (jit, vmap, grad); no check of finiteness (it may be traced).
    """
    x = jnp.asarray(signal)
    if jnp.iscomplexobj(x) or x.ndim < 1 or x.shape[-1] < 4:
        raise ValueError(f"signal must be real with at least 4 samples, got {x.shape} {x.dtype}")
    x = x.astype(jnp.float64)
    _require_window(window)
    w, s = _bin_scale(window, x.shape[-1])
    if remove_mean:
        x = x - jnp.mean(x, axis=-1, keepdims=True)
    return jnp.fft.rfft(x * jnp.asarray(w), axis=-1) * jnp.asarray(s.astype(np.complex128))


def amplitude_core(signal, window: str = "hann", remove_mean: bool = True) -> jax.Array:
    """`|spectrum_core(signal, window, remove_mean)|`, written so that its derivative is finite
    (zero) where a bin is exactly zero. Shape `(..., n // 2 + 1)`."""
    z = spectrum_core(signal, window, remove_mean)
    return safe_sqrt(jnp.real(z) ** 2 + jnp.imag(z) ** 2)


# ---------------------------------------------------------------- the window kernel, in numpy


def _dirichlet(x, n):
    """`sin(n x/2) / sin(x/2)` (`n cos(n x/2) / cos(x/2)` where `sin(x/2) = 0`)."""
    s = np.sin(0.5 * x)
    small = np.abs(s) < 1e-12
    return np.where(
        small,
        n * np.cos(0.5 * n * x) / np.cos(0.5 * x),
        np.sin(0.5 * n * x) / np.where(small, 1.0, s),
    )


def window_kernel(window: str, n: int, nu) -> np.ndarray:
    """Normalised complex response `g(nu) = W(2 pi nu / n) / W(0)` of the `n`-sample window at
    an offset of `nu` bins (exact, closed form: a sum of shifted Dirichlet kernels)."""
    _require_window(window)
    nu = np.asarray(nu, float)
    theta = 2 * np.pi * nu / n
    a = _COSINE_SUM[window]
    r = np.zeros_like(theta)
    r0 = 0.0
    for j, aj in enumerate(a):
        beta = 2 * np.pi * j / (n - 1)
        r = r + 0.5 * aj * (_dirichlet(theta - beta, n) + _dirichlet(theta + beta, n))
        r0 += aj * float(_dirichlet(np.asarray(beta), n))
    return np.exp(-0.5j * theta * (n - 1)) * r / r0


def fit_lines(values, bins, window: str, n: int):
    """True frequency (in bins) and amplitude of the line at each peak bin.

    **Arguments:**

    - `values`: one-sided spectrum as [`bearingjax.internal.spectrum_core`][] scales it; complex
      (preferred: the model then includes the line's negative-frequency image, which matters for
      `"rect"`) or magnitudes.
    - `bins`: integer indices of the peaks (local maxima), each with a neighbour on both sides.
    - `window`, `n`: the window and the number of samples the spectrum was made from.

    **Returns:** `(position, amplitude)` arrays: the line's position `m + delta` in bins and its
    amplitude. Fits the model of the module docstring to the three bins `m-1, m, m+1` by least
    squares (linear in the complex amplitude; in `delta`, a grid on `[-0.75, 0.75]` then a
    golden-section search); exact for one isolated sinusoid up to the far leakage of other lines
    (and, within a few bins of 0 Hz, of the removed mean).
    """
    _require_window(window)
    values = np.asarray(values)
    m = np.asarray(bins, int).reshape(-1)
    if m.size == 0:
        return np.zeros(0), np.zeros(0)
    if np.any(m < 1) or np.any(m > values.shape[-1] - 2):
        raise ValueError("each peak bin needs a neighbour on both sides")
    q = m[:, None] + np.arange(-1, 2)  # (P, 3)
    obs = values[q]
    scale = np.where((q == 0) | ((n % 2 == 0) & (q == n // 2)), 0.5, 1.0)[:, None, :]
    is_complex = np.iscomplexobj(obs)
    obs = obs[:, None, :]  # (P, 1, 3)

    def solve(delta):  # delta (P, G) -> residual, amplitude
        j = np.arange(-1, 2)[None, None, :]
        g1 = window_kernel(window, n, j - delta[..., None]) * scale
        if not is_complex:
            k = np.abs(g1)
            kk = np.sum(k * k, -1)
            ka = np.sum(k * obs, -1)
            amp = ka / kk
            return np.sum(obs * obs, -1) - amp * ka, amp
        g2 = window_kernel(window, n, 2 * m[:, None, None] + j + delta[..., None]) * scale
        b1, b2 = g1 + g2, 1j * (g1 - g2)

        def dot(x, y):
            return np.sum(np.real(np.conj(x) * y), -1)

        a11, a12, a22 = dot(b1, b1), dot(b1, b2), dot(b2, b2)
        r1, r2 = dot(b1, obs), dot(b2, obs)
        det = a11 * a22 - a12 * a12
        det = np.where(det > 1e-300, det, np.inf)  # (a line at 0 Hz: no phase to fit)
        u = (a22 * r1 - a12 * r2) / det
        v = (a11 * r2 - a12 * r1) / det
        return dot(obs, obs) - (u * r1 + v * r2), np.hypot(u, v)

    # A coarse grid, then a golden-section search in the best cell (1e-6 bin).
    grid = np.linspace(-0.75, 0.75, 13)
    res, _ = solve(np.broadcast_to(grid, (m.size, grid.size)))
    best = grid[np.argmin(res, axis=1)]
    lo, hi = np.maximum(best - 0.125, -0.75), np.minimum(best + 0.125, 0.75)
    r = 0.5 * (np.sqrt(5.0) - 1.0)
    x1, x2 = hi - r * (hi - lo), lo + r * (hi - lo)
    f1, f2 = solve(x1[:, None])[0][:, 0], solve(x2[:, None])[0][:, 0]
    for _ in range(26):
        left = f1 < f2  # the minimum lies in [lo, x2]
        hi, lo = np.where(left, x2, hi), np.where(left, lo, x1)
        x_new = np.where(left, hi - r * (hi - lo), lo + r * (hi - lo))
        f_new = solve(x_new[:, None])[0][:, 0]
        x1, x2, f1, f2 = (
            np.where(left, x_new, x2),
            np.where(left, x1, x_new),
            np.where(left, f_new, f2),
            np.where(left, f1, f_new),
        )
    centre = 0.5 * (lo + hi)
    _, amp = solve(centre[:, None])
    return m + centre, amp[:, 0]


@dataclass(frozen=True)
class Spectrum:
    """Single-sided amplitude spectrum: `frequencies` (Hz), `amplitudes` (the signal's unit; a
    sinusoid of amplitude A reads A at its bin, window-corrected), `resolution` = 1/T (Hz),
    `window`, the signal's `name` and `unit`, and (from [`bearingjax.amplitude_spectrum`][]) the
    `complex_amplitudes` (`amplitudes == |complex_amplitudes|`) and `n_samples`, which the
    line interpolation uses (without them it fits magnitudes, for `n = 2 (bins - 1)`)."""

    frequencies: np.ndarray
    amplitudes: np.ndarray
    resolution: float
    window: str
    name: str = ""
    unit: str = ""
    complex_amplitudes: np.ndarray | None = None
    n_samples: int | None = None

    @property
    def samples(self) -> int:
        return self.n_samples if self.n_samples is not None else 2 * (len(self.amplitudes) - 1)

    def interpolate(self, bins):
        """True `(frequency (Hz), amplitude)` arrays of the lines whose peaks are at the given
        bin indices (each with a neighbour on both sides), by `fit_lines`."""
        v = self.complex_amplitudes if self.complex_amplitudes is not None else self.amplitudes
        pos, amp = fit_lines(v, bins, self.window, self.samples)
        return pos * self.resolution, amp

    def amplitude_at(self, frequency: float, bins: int = 1) -> float:
        """Amplitude of the strongest line within +-`bins` of `frequency`: its true (interpolated)
        amplitude where the largest bin value there is a local maximum of the spectrum (a line
        peaks there), else that largest bin value (no line peaks within the bins: the value is
        leakage from elsewhere, or noise). 0 when the bins lie outside the spectrum."""
        i = int(round(frequency / self.resolution))
        lo, hi = max(i - bins, 0), min(i + bins + 1, len(self.amplitudes))
        if hi <= lo:
            return 0.0
        a = self.amplitudes
        m = lo + int(np.argmax(a[lo:hi]))
        if 1 <= m <= len(a) - 2 and a[m] >= a[m - 1] and a[m] >= a[m + 1] and a[m] > 0:
            return float(self.interpolate([m])[1][0])
        return float(a[m])


def amplitude_spectrum(
    signal,
    dt: float,
    window: str = "hann",
    name: str = "",
    unit: str = "",
    remove_mean: bool = True,
) -> Spectrum:
    """Single-sided amplitude spectrum of a uniformly sampled real signal (numpy-facing wrapper
    of [`bearingjax.internal.spectrum_core`][]).

    **Arguments:** `signal` shape `(n,)`; `dt` sample interval (s); `window` `"hann"`
    (default), `"flattop"` or `"rect"`; `remove_mean` subtracts the static part (the
    preload), which would otherwise leak into low bins.

    **Returns:** [`bearingjax.Spectrum`][] with resolution `1/(n dt)`; its bin values read a line
    between bins low (scalloping), [`bearingjax.find_peaks`][] and
    [`bearingjax.Spectrum.amplitude_at`][] give the true amplitude.

    **Raises:** ValueError for a signal that is not 1-D with at least 4 finite samples, a
    non-positive `dt` or an unknown window.
    """
    x = np.asarray(signal, float)
    if x.ndim != 1 or x.size < 4:
        raise ValueError(f"signal must be 1-D with at least 4 samples, got shape {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("signal contains NaN or inf")
    dt = float(dt)  # a JAX scalar (SimulationResult.dt) would mix into numpy's int arrays
    if not dt > 0:
        raise ValueError(f"dt must be positive, got {dt!r}")
    _require_window(window)
    z = np.asarray(spectrum_core(x, window, remove_mean))
    f = np.fft.rfftfreq(x.size, dt)
    return Spectrum(f, np.abs(z), float(1.0 / (x.size * dt)), window, name, unit, z, x.size)


# ---------------------------------------------------------------- band levels


class Band(eqx.Module):
    """A frequency band `[low_hz, high_hz)` with a `name` and the `quantity` its level is
    meant for (`"velocity"` for ISO 15242; informational: [`bearingjax.band_rms`][] measures
    whatever signal it gets, see its `derivative`). Edges may be traced (e.g. scaled with a vmapped
    speed)."""

    name: str = eqx.field(static=True)
    low_hz: float | jax.Array
    high_hz: float | jax.Array
    quantity: str = eqx.field(static=True, default="")

    def __check_init__(self):
        try:
            lo, hi = float(self.low_hz), float(self.high_hz)
        except (
            TypeError,
            jax.errors.ConcretizationTypeError,
            jax.errors.TracerArrayConversionError,
        ):
            return
        if not (0 <= lo < hi):
            raise ValueError(f"band {self.name!r}: need 0 <= low_hz < high_hz, got [{lo}, {hi})")

    def scaled(self, factor) -> "Band":
        """The band with both edges multiplied by `factor`."""
        return Band(self.name, self.low_hz * factor, self.high_hz * factor, self.quantity)


ISO15242_REFERENCE_RPM = 1800.0
ISO15242_BANDS = (
    Band("low", 50.0, 300.0, "velocity"),
    Band("medium", 300.0, 1800.0, "velocity"),
    Band("high", 1800.0, 10000.0, "velocity"),
)


def iso15242_bands(speed_rpm=None, scale_with_speed: bool = False) -> tuple:
    """ISO 15242-1's velocity bands: low 50-300 Hz, medium 300-1800 Hz, high 1800-10000 Hz,
    defined for a test at 1800 rpm.

    **Arguments:** `scale_with_speed` (default False: the standard's edges, as an ISO 15242
    test at 1800 rpm uses them) multiplies the edges by `speed_rpm / 1800` so that they keep
    their place relative to the bearing's frequencies at another speed; `speed_rpm` (may be
    traced) is then required, and is ignored otherwise.

    **Returns:** tuple of three [`bearingjax.Band`][].
    """
    if not scale_with_speed:
        return ISO15242_BANDS
    if speed_rpm is None:
        raise ValueError("scale_with_speed=True needs speed_rpm")
    if isinstance(speed_rpm, (int, float)) and not speed_rpm > 0:
        raise ValueError(f"speed_rpm must be positive, got {speed_rpm!r}")
    return tuple(b.scaled(speed_rpm / ISO15242_REFERENCE_RPM) for b in ISO15242_BANDS)


def band_rms(
    signal, bands, dt=None, *, window: str = "hann", remove_mean: bool = True, derivative: int = 0
) -> jax.Array:
    """RMS of a signal in frequency bands, from its one-sided spectrum (jit/vmap/grad-able).

    `rms^2 = sum_{low <= f_k < high} P_k / ENBW`, with `P_k = |S_k|^2 / 2` (`|S_k|^2` at
    0 Hz and Nyquist), `S` as [`bearingjax.internal.spectrum_core`][] scales it and `ENBW` the
    window's `equivalent_noise_bandwidth`: a sinusoid of amplitude `A` whose main lobe lies in a
    band gives `A / sqrt(2)` wherever it falls between bins, and white noise gives its RMS; over
    all bins the result is `sqrt(sum(w^2 x^2) / sum(w^2))` exactly (Parseval; with `"rect"`
    the RMS of the mean-removed signal).

    **Arguments:**

    - `signal`: samples `(..., n)` with `dt` (s), or a [`bearingjax.Spectrum`][] (uses its window
      and complex amplitudes; `dt`, `window`, `remove_mean` ignored).
    - `bands`: sequence of [`bearingjax.Band`][] (e.g. [`bearingjax.iso15242_bands`][]) or an array
      `(B, 2)` of `[low, high)` edges in Hz.
    - `derivative`: weight each bin by `(2 pi f_k)^derivative`: 1 gives velocity from a
      displacement (ISO 15242 levels), 2 acceleration (a per-bin weighting: exact for lines on
      bins, within `~ derivative / b` relative for a line `b` bins from 0 Hz).

    **Returns:** array `(..., B)` in the signal's unit (times s^-derivative).

    **Raises:** ValueError for a band above the Nyquist frequency or bad arguments (when the
    edges are concrete).
    """
    if derivative not in (0, 1, 2):
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative!r}")
    if isinstance(signal, Spectrum):
        window, n = signal.window, signal.samples
        v = (
            signal.complex_amplitudes
            if signal.complex_amplitudes is not None
            else signal.amplitudes
        )
        z = jnp.asarray(v)
        f = jnp.asarray(signal.frequencies, float)
    else:
        if dt is None:
            raise ValueError("band_rms of a signal needs dt (the sample interval, s)")
        z = spectrum_core(signal, window, remove_mean)
        n = jnp.shape(signal)[-1]
        f = jnp.arange(n // 2 + 1, dtype=jnp.float64) / (n * dt)
    _require_window(window)
    if isinstance(bands, Band):
        raise ValueError("bands must be a sequence of Band (wrap a single band in a tuple)")
    if len(bands) and isinstance(bands[0], Band):
        edges = jnp.stack(
            [
                jnp.stack([jnp.asarray(b.low_hz, float), jnp.asarray(b.high_hz, float)])
                for b in bands
            ]
        )
    else:
        edges = jnp.asarray(bands, float)
    if edges.ndim != 2 or edges.shape[1] != 2 or edges.shape[0] == 0:
        raise ValueError(f"bands must be Band objects or an array (B, 2), got shape {edges.shape}")
    ce, cf = concrete_array(edges), concrete_array(f[-1])
    if ce is not None and cf is not None:
        if np.any(ce[:, 0] < 0) or np.any(ce[:, 1] <= ce[:, 0]):
            raise ValueError(f"band edges must satisfy 0 <= low < high, got {ce.tolist()}")
        # A band may end half a bin above the last (Nyquist) bin, to include it.
        if np.any(ce[:, 1] > cf * (1 + 1 / n)):
            raise ValueError(
                f"bands {ce.tolist()} Hz reach above the Nyquist frequency {cf:g} Hz"
                " (sample faster or drop the band)"
            )
    power = jnp.real(z) ** 2 + jnp.imag(z) ** 2
    half = np.full(n // 2 + 1, 0.5)
    half[0] = 1.0
    if n % 2 == 0:
        half[-1] = 1.0
    power = power * jnp.asarray(half)
    if derivative:
        power = power * (2 * jnp.pi * f) ** (2 * derivative)
    inside = (f >= edges[:, :1]) & (f < edges[:, 1:])  # (B, bins)
    p = jnp.sum(jnp.where(inside, power[..., None, :], 0.0), axis=-1)
    return safe_sqrt(p / equivalent_noise_bandwidth(window, n))
