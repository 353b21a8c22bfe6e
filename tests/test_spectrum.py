"""The spectrum core (jnp) against numpy, the window kernel, true line amplitudes and
frequencies between bins, and band levels (Parseval, sinusoids, vmap, gradients)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax._spectrum import equivalent_noise_bandwidth, window_function, window_kernel

N, DT = 2048, 1e-4  # 0.2048 s at 10 kHz: bins of 4.88 Hz
WINDOWS = ("hann", "flattop", "rect")


def reference_amplitudes(x, window, remove_mean=True):
    """The numpy definition the library had before the jnp core (kept here as the reference)."""
    x = np.asarray(x, float)
    if remove_mean:
        x = x - x.mean()
    w = window_function(window, x.size)
    amp = np.abs(np.fft.rfft(x * w)) / w.sum()
    amp[1:] *= 2.0
    if x.size % 2 == 0:
        amp[-1] /= 2.0
    return amp


def sinusoid(amplitude, bin_position, phase=0.4, n=N, offset=0.0):
    t = np.arange(n) * DT
    return amplitude * np.cos(2 * np.pi * bin_position / (n * DT) * t + phase) + offset


@pytest.mark.parametrize("n", [N, N + 1])
def test_core_matches_numpy_reference(n):
    rng = np.random.default_rng(0)
    x = rng.normal(size=(2, n)) + 3.0
    for window in WINDOWS:
        for remove_mean in (True, False):
            ref = reference_amplitudes(x[0], window, remove_mean)
            spec = bj.amplitude_spectrum(x[0], DT, window=window, remove_mean=remove_mean)
            assert np.max(np.abs(spec.amplitudes - ref)) <= 1e-12 * np.max(ref)
            assert np.allclose(spec.frequencies, np.fft.rfftfreq(n, DT), rtol=0, atol=1e-9)
            assert_rel(spec.resolution, 1 / (n * DT), 1e-14)
        # Batched leading axes and the complex values: each row is rfft(x w) scaled.
        z = np.asarray(bji.spectrum_core(x, window))
        w = window_function(window, n)
        ref = np.fft.rfft((x - x.mean(-1, keepdims=True)) * w) * 2 / w.sum()
        ref[:, 0] /= 2
        if n % 2 == 0:
            ref[:, -1] /= 2
        assert np.max(np.abs(z - ref)) <= 1e-12 * np.max(np.abs(ref))
        assert np.allclose(
            np.asarray(bji.amplitude_core(x, window)), np.abs(ref), rtol=1e-12, atol=1e-15
        )


def test_amplitude_core_derivatives():
    x0 = jnp.asarray(sinusoid(1.0, 300.0, phase=0.0))

    @jax.jit
    @jax.jacfwd
    def d(a):  # the line's bin, and every bin together
        amp = bji.amplitude_core(a * x0)
        return jnp.stack([amp[300], jnp.sum(amp)])

    assert float(d(jnp.asarray(1.3))[0]) == pytest.approx(1.0, rel=1e-8)
    assert np.all(np.isfinite(d(jnp.asarray(0.0))))  # every bin is exactly zero there


def test_core_refuses_bad_input():
    with pytest.raises(ValueError, match="window"):
        bj.amplitude_spectrum(np.ones(16), DT, window="kaiser")
    with pytest.raises(ValueError, match="NaN"):
        bj.amplitude_spectrum(np.r_[np.ones(15), np.nan], DT)
    with pytest.raises(ValueError, match="4 samples"):
        bji.spectrum_core(jnp.ones(3))


def test_window_kernel_is_the_windows_transform():
    nu = np.array([0.0, 0.3, -0.5, 1.7, -2.2, 40.5, 63.6])
    for window in WINDOWS:
        for n in (64, 65):
            w = window_function(window, n)
            dtft = np.exp(-2j * np.pi * np.outer(nu, np.arange(n)) / n) @ w / w.sum()
            assert np.max(np.abs(window_kernel(window, n, nu) - dtft)) < 1e-13
        assert_rel(
            equivalent_noise_bandwidth(window, 4096),
            {"hann": 1.5, "flattop": 3.7702, "rect": 1.0}[window],
            2e-3,
            window,
        )


@pytest.mark.parametrize("window", WINDOWS)
def test_off_bin_line_reads_its_true_amplitude_and_frequency(window):
    for n in (N, N + 1):
        for frac in (0.0, 0.25, 0.5, 0.37, -0.3141, 0.4999):
            b = 300 + frac
            spec = bj.amplitude_spectrum(sinusoid(1.3, b, n=n, offset=0.2), DT, window=window)
            p = bj.find_peaks(spec)[0]
            assert abs(p.amplitude - 1.3) < 1e-6, (n, frac, p.amplitude)
            assert abs(p.frequency / spec.resolution - b) < 1e-3, (n, frac, p.frequency)
            assert_rel(spec.amplitude_at(b * spec.resolution), 1.3, 1e-6)
            # The bin itself is where the peak was found.
            assert abs(p.bin_frequency / spec.resolution - b) <= 0.5 + 1e-3
            k = int(round(p.bin_frequency / spec.resolution))
            assert p.bin_amplitude == spec.amplitudes[k]
    # Scalloping, which the interpolation removes: half-way between bins Hann reads 15 % low.
    spec = bj.amplitude_spectrum(sinusoid(1.0, 300.5), DT)
    assert 0.84 < bj.find_peaks(spec)[0].bin_amplitude < 0.86


def test_line_from_magnitudes_only():
    """A Spectrum built from magnitudes alone (no complex values) still reads true amplitudes
    (the line's negative-frequency image is then neglected: fine for Hann and flattop)."""
    for window in ("hann", "flattop"):
        for frac in (0.25, 0.5, -0.37):
            s = bj.amplitude_spectrum(sinusoid(2.0, 200 + frac), DT, window=window)
            s = bj.Spectrum(s.frequencies, s.amplitudes, s.resolution, window)
            p = bj.find_peaks(s)[0]
            assert abs(p.amplitude - 2.0) < 2e-3 * 2.0, (window, frac, p.amplitude)
            assert abs(p.frequency / s.resolution - 200 - frac) < 0.02


def test_amplitude_at_without_a_line_is_the_bin_value():
    spec = bj.amplitude_spectrum(sinusoid(1.0, 300.3), DT)
    f = 310 * spec.resolution  # on the Hann lobe's skirt: no local maximum within +-1 bin
    assert spec.amplitude_at(f) == pytest.approx(np.max(spec.amplitudes[309:312]), rel=1e-14)
    assert spec.amplitude_at(1e9) == 0.0


# ---------------------------------------------------------------- band levels

BANDS = ((100.0, 1000.0), (1000.0, 3000.0), (0.0, 5000.0 + 1e-6))


def test_band_rms_parseval_on_noise():
    rng = np.random.default_rng(1)
    x = 0.7 * rng.normal(size=N)
    xm = x - x.mean()
    full = np.array([[0.0, 1 / (2 * DT) + 1e-6]])
    assert_rel(bj.band_rms(x, full, DT, window="rect")[0], np.std(x), 1e-12, "rect Parseval")
    for window in ("hann", "flattop"):
        w = window_function(window, N)
        exact = np.sqrt(np.sum(w**2 * xm**2) / np.sum(w**2))  # the identity band_rms obeys
        got = float(bj.band_rms(x, full, DT, window=window)[0])
        assert_rel(got, exact, 1e-12, window)
        assert_rel(got, 0.7, 0.05, window)  # and white noise reads its RMS
    # Bands of white noise share the power in proportion to their width.
    lev = np.asarray(bj.band_rms(x, BANDS, DT))
    assert_rel(lev[0] ** 2 / lev[2] ** 2, 900 / 5000, 0.15)


@pytest.mark.parametrize("window", WINDOWS)
def test_band_rms_of_a_sinusoid(window):
    for frac in (0.0, 0.5, 0.37):
        b = 150 + frac  # 734 Hz, in the first band (edges 20 bins away)
        lev = np.asarray(bj.band_rms(sinusoid(1.5, b), BANDS, DT, window=window))
        tol = 2e-2 if window == "rect" else 1e-6  # rect leaks 1/(pi nu) beyond the band
        assert_rel(lev[0], 1.5 / np.sqrt(2), tol, f"{window} {frac}")
        assert lev[1] < (0.1 if window == "rect" else 1e-4) * lev[0]
    # The same from a Spectrum, and the ISO 15242 velocity from a displacement.
    x = sinusoid(1e-6, 150.0)
    spec = bj.amplitude_spectrum(x, DT)
    assert_rel(bj.band_rms(spec, BANDS)[0], 1e-6 / np.sqrt(2), 1e-9)
    v = bj.band_rms(x, bj.iso15242_bands()[:2], DT, derivative=1)
    f0 = 150.0 / (N * DT)
    assert_rel(v[1], 2 * np.pi * f0 * 1e-6 / np.sqrt(2), 1e-2, "velocity band")


def test_iso15242_bands_and_refusals():
    b = bj.iso15242_bands()
    assert [(x.name, x.low_hz, x.high_hz, x.quantity) for x in b] == [
        ("low", 50.0, 300.0, "velocity"),
        ("medium", 300.0, 1800.0, "velocity"),
        ("high", 1800.0, 10000.0, "velocity"),
    ]
    assert bj.iso15242_bands(speed_rpm=3600.0) == b  # scaling is off by default
    s = bj.iso15242_bands(speed_rpm=900.0, scale_with_speed=True)
    assert [(x.low_hz, x.high_hz) for x in s] == [(25.0, 150.0), (150.0, 900.0), (900.0, 5000.0)]
    with pytest.raises(ValueError, match="Nyquist"):
        bj.band_rms(np.ones(64), b, DT)  # 10 kHz edge, 5 kHz Nyquist
    with pytest.raises(ValueError, match="low_hz"):
        bj.Band("bad", 300.0, 50.0)
    with pytest.raises(ValueError, match="speed_rpm"):
        bj.iso15242_bands(scale_with_speed=True)


def test_band_rms_vmap_jit_and_traced_edges():
    rng = np.random.default_rng(2)
    x = jnp.asarray(rng.normal(size=(3, N)))
    batched = bj.band_rms(x, BANDS, DT)
    mapped = jax.vmap(lambda s: bj.band_rms(s, BANDS, DT))(x)
    loop = np.stack([np.asarray(bj.band_rms(s, BANDS, DT)) for s in np.asarray(x)])
    assert batched.shape == (3, 3)
    assert np.allclose(batched, loop, rtol=1e-13) and np.allclose(mapped, loop, rtol=1e-13)

    # Band edges scaled with a traced speed (Monte Carlo over speed).
    @jax.jit
    def levels(sig, rpm):
        return bj.band_rms(sig, bj.iso15242_bands(rpm, scale_with_speed=True), DT)

    got = jax.vmap(levels, in_axes=(None, 0))(x[0], jnp.array([450.0, 900.0]))
    for k, rpm in enumerate((450.0, 900.0)):
        want = bj.band_rms(x[0], bj.iso15242_bands(rpm, scale_with_speed=True), DT)
        assert np.allclose(got[k], want, rtol=1e-13)


def test_band_rms_gradient_matches_central_differences():
    t = jnp.arange(N, dtype=float) * DT
    rng = np.random.default_rng(4)
    noise = jnp.asarray(0.05 * rng.normal(size=N))

    @jax.jit
    def level(p):  # amplitude and frequency (Hz) of a line near the first band's upper edge
        x = p[0] * jnp.sin(2 * jnp.pi * p[1] * t) + noise
        return bj.band_rms(x, BANDS, DT)[0]

    p0 = jnp.array([1.2, 990.0])
    g = jax.grad(level)(p0)
    for i, h in ((0, 1e-5), (1, 1e-3)):
        e = jnp.zeros(2).at[i].set(h)
        fd = (level(p0 + e) - level(p0 - e)) / (2 * h)
        assert_rel(g[i], fd, 1e-6, f"d level / d p[{i}]")
    assert abs(float(g[1])) > 1e-4  # the line straddles the edge: frequency matters
