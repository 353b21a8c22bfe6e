"""Long records (issue 18): Welch spectra, the model's Welch spectrum from its lines, the Gamma
likelihood of an averaged power, and a long record of the time solve identified by its Welch
spectrum with error bars that cover."""

import jax.numpy as jnp
import numpy as np
import pytest
from test_identify_sensor import CHANNELS, NOISE, RATE, START, TRUTH, UNKNOWNS, waviness

import bearingjax as bj
from bearingjax._identify.noise import deviance_residual
from bearingjax._identify.welch import (
    effective_averages,
    gamma_curvature,
    gamma_nll,
    gamma_reference,
    line_welch,
    noise_median,
    noise_threshold,
    welch_core,
    welch_layout,
)
from bearingjax._spectrum import window_kernel

FS, N = 10_000.0, 1000  # 10 Hz bins


def _record(f, a, t0, n_total):
    t = t0 + np.arange(n_total) / FS
    return np.real((a[:, None] * np.exp(2j * np.pi * f[:, None] * t[None, :])).sum(0))


@pytest.mark.parametrize("lines", [5, 2])  # segment form (K <= 2L) and pair form (K > 2L)
def test_the_welch_spectrum_of_lines_is_the_averaged_segments_of_their_record(lines):
    """Lines between bins, two of them 0.15 bins apart (they beat within the record), one
    exactly 2 bins from another (at 50 % overlap it keeps its phase from segment to segment),
    one near 0 Hz (the mean removal): exact to round-off in both forms."""
    f = np.array([1234.5, 1236.0, 2000.0, 2020.0, 55.0])[:lines]
    a = np.array([1.0, 0.3, 0.5j, 0.2 + 0.1j, 2.0])[:lines]
    seg, hop, k = welch_layout(20_000, N, 0.5)
    assert (seg, hop, k) == (1000, 500, 39)
    ref = np.asarray(welch_core(jnp.asarray(_record(f, a, 0.013, 20_000)), seg, hop, k))
    mod = np.asarray(line_welch(f, {"c": jnp.asarray(a)}, 0.013, FS, N, hop, k, N // 2 + 1)["c"])
    assert np.max(np.abs(mod - ref)) < 1e-12 * ref.max()
    if lines == 5:  # the coherent pair 2 bins apart: an incoherent sum of powers would miss it
        q = np.arange(N // 2 + 1)
        inc = np.sqrt(sum(np.abs(ai) ** 2 * np.abs(window_kernel("hann", N,
                      q - fi * N / FS)) ** 2 for fi, ai in zip(f, a)))  # fmt: skip
        assert np.max(np.abs(inc - ref)[198:205]) > 0.05 * np.max(ref[198:205])


def test_a_welch_spectrum_is_a_magnitude_spectrum_of_the_segments_grid(tmp_path):
    rng = np.random.default_rng(0)
    x = {"x": _record(np.array([1230.0]), np.array([2.0]), 0, 20_000) + rng.normal(size=20_000)}
    m = bj.MeasuredSpectrum.from_signals(x, FS, segment=N, overlap=0.5)
    assert (m.averages, m.hop, m.is_complex, m.resolution) == (39, 500, False, 10.0)
    assert m.channels["x"][123] == pytest.approx(2.0, rel=0.02)  # a line on a bin reads A
    for back in (bj.MeasuredSpectrum.load_npz(m.save_npz(tmp_path / "w.npz")),
                 bj.MeasuredSpectrum.load_csv(m.save_csv(tmp_path / "w.csv"))):  # fmt: skip
        assert back.welch == (39, 500) and np.allclose(back.channels["x"], m.channels["x"])
    with pytest.raises(ValueError, match="no phases"):
        bj.MeasuredSpectrum.from_signals(x, FS, True, segment=N)
    with pytest.raises(ValueError, match="even number of samples >= 16"):
        bj.MeasuredSpectrum.from_signals(x, FS, segment=999)
    with pytest.raises(ValueError, match="longer than the record"):
        bj.MeasuredSpectrum.from_signals(x, FS, segment=40_000)
    with pytest.raises(ValueError, match="overlap must be in 0..0.9"):
        bj.MeasuredSpectrum.from_signals(x, FS, segment=N, overlap=0.95)
    with pytest.raises(ValueError, match="magnitude spectrum"):
        bj.MeasuredSpectrum(m.frequencies, {"x": m.channels["x"] + 0j}, True, averages=3, hop=5)


def test_averaged_noise_has_the_gamma_statistics_the_likelihood_assumes():
    """White noise through 39 segments at 50 % overlap: worth 37 independent ones (the Hann
    overlap correlation); median, variance and tail of the averaged power as claimed."""
    seg, hop, k = welch_layout(20_000, N, 0.5)
    k_eff = effective_averages(seg, hop, k)
    assert 36 < k_eff < 38 and effective_averages(seg, seg, k) == k  # no overlap: K
    w = np.hanning(N)
    sz = np.sqrt(0.5 * (2 / w.sum()) ** 2 * np.sum(w**2))
    z = np.random.default_rng(1).normal(size=(300, 20_000))
    m = np.asarray(welch_core(jnp.asarray(z), seg, hop, k))[:, 10:-10] / sz
    assert np.median(m) == pytest.approx(noise_median(k_eff), rel=0.005)
    assert noise_median(1.0) == pytest.approx(np.sqrt(2 * np.log(2)))  # Rayleigh
    assert np.var(m**2) == pytest.approx(4 / k_eff, rel=0.05)
    t = noise_threshold(k_eff, 1e-3)
    assert np.mean(m > t) == pytest.approx(1e-3, rel=0.25)
    assert noise_threshold(1.0, 1e-3) == pytest.approx(np.sqrt(2 * np.log(1e3)))


def test_the_gamma_residual_is_the_deviance_and_has_the_chi_square_information():
    sigma, k = 1.0, 30.0
    m = np.array([0.5, 1.4, 1.5, 3.0, 30.0])
    a_ref, g_ref, c_ref = gamma_reference(m, sigma, k)
    assert a_ref[0] == 0 and a_ref[1] == 0  # at the floor's mean power: no line
    assert a_ref[-1] == pytest.approx(np.sqrt(900 - 2), rel=1e-3)  # E = a^2 + 2 sigma^2
    # high SNR: the information on a is K / sigma^2 (a fixed-shape Gamma would give 4K/a^2)
    assert c_ref[-1] == pytest.approx(k / sigma**2, rel=0.01)
    grid = np.linspace(0, 40, 4001)
    for i, mi in enumerate(m):
        g = np.asarray(gamma_nll(grid, mi, sigma, k))
        assert np.min(g) >= g_ref[i] - 1e-9  # a* is the minimum
        a = jnp.asarray([0.2 * a_ref[i] + 0.3, a_ref[i] + 1.0])
        r = deviance_residual(gamma_nll(a, mi, sigma, k), a, sigma, a_ref[i], g_ref[i], c_ref[i])
        assert np.allclose(0.5 * np.asarray(r) ** 2, np.asarray(gamma_nll(a, mi, sigma, k))
                           - g_ref[i], rtol=1e-8)  # fmt: skip
    assert float(gamma_curvature(a_ref[-1], m[-1], sigma, k)) == pytest.approx(c_ref[-1])


@pytest.fixture(scope="module")
def long_record():
    """The 15-ball pair of test_identify_sensor, 0.3 s of the time solve (6 segments of 50 ms,
    11 at 50 % overlap)."""
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    res = bj.simulate(model, waviness(*TRUTH), duration=0.3, transient=0.05, sample_rate=RATE,
                      rtol=1e-9, atol=1e-11)  # fmt: skip
    ch = res.channels()
    return model, {k: np.asarray(ch[k], float) for k in CHANNELS}


def _noisy(clean, seed, scale, n=None):
    rng = np.random.default_rng(seed)
    return {k: (v + scale * NOISE[k] * rng.normal(size=v.size))[:n] for k, v in clean.items()}


@pytest.mark.slow
def test_a_long_record_is_identified_by_its_welch_spectrum(long_record):
    """Noise 3x the sensor test's: from one 50 ms segment the errors are 2-3 %; from the
    Welch spectrum of the 0.3 s record (11 segments) 3x smaller, the amplitudes within 5 % and
    3 standard errors, the silent axial cell named, and the time solve of the whole record,
    averaged the same way, within 1 % of the fit's model in the bands."""
    model, clean = long_record
    sig = _noisy(clean, 0, 3.0)
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, segment=1000)
    assert meas.welch == (11, 500)
    out = bj.identify(model, meas, UNKNOWNS, waviness(*START), method="spectral", progress=False)
    err = np.abs(out.values - TRUTH)
    assert out.misfit == "likelihood" and out.converged
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    assert out.information["silent"] == ["Fz[0]"]
    assert max(out.check["difference"].values()) < 0.01, out.check["difference"]
    one = bj.MeasuredSpectrum.from_signals(_noisy(clean, 0, 3.0, 1000), RATE, is_complex=False)
    o1 = bj.identify(model, one, UNKNOWNS, waviness(*START), method="spectral", progress=False,
                     final_check=False)  # fmt: skip
    assert np.all(out.standard_errors < 0.4 * o1.standard_errors), (out.table(), o1.table())


@pytest.mark.slow
def test_welch_error_bars_cover_over_fifty_long_records(long_record):
    """50 long records, new noise each, the unknowns' lines 10-40 dB over it: the 95 %
    intervals of the Gamma likelihood's sandwich hold the truth in 90-99 % of the cases."""
    model, clean = long_record
    rng = np.random.default_rng(11)
    z = []
    for i in range(50):
        scale = 10 ** ((37 - rng.uniform(10, 40)) / 20)  # per segment, as in one record
        meas = bj.MeasuredSpectrum.from_signals(_noisy(clean, 500 + i, scale), RATE, segment=1000)
        out = bj.identify(model, meas, UNKNOWNS, waviness(*START), method="spectral",
                          progress=False, final_check=False)  # fmt: skip
        assert out.converged
        z += [(v - t) / s for ok, v, s, t in zip(out.identifiable, out.values,
                                                 out.standard_errors, TRUTH) if ok]  # fmt: skip
    z = np.abs(np.array(z))
    assert len(z) >= 95  # 11 segments see lines that one record would hold at its floor
    assert 0.90 <= np.mean(z < 1.96) <= 0.99, np.sort(z)
    assert np.all(z < 4.5)


def test_the_welch_sandwich_is_the_scatter_of_the_estimate():
    """One line between bins (122.3), 11 segments at 50 % overlap, 16 dB a segment: the
    amplitude fitted under the Gamma likelihood over 5 bins, 200 records. The sandwich (drawn
    around the line's own segment spectra) is the estimate's scatter within its sampling error;
    the Gamma's own Fisher information alone would be 30 % narrow (the overlap and the bins'
    correlation). Drawn from 24 of 119 segments and scaled, the same as drawn whole (5 %)."""
    import jax
    from scipy.optimize import minimize_scalar

    from bearingjax._identify.welch import line_segments, welch_sandwich

    n, hop, k, rate, b, std = N, 500, 11, FS, 122.3, 2.0
    band = np.arange(120, 125)
    g = np.abs(window_kernel("hann", n, band - b))
    wn = np.hanning(n)
    sigma = std * np.sqrt(0.5 * (2 / wn.sum()) ** 2 * np.sum(wn**2))
    k_eff = effective_averages(n, hop, k)
    nll = jax.jit(lambda a, m: jnp.sum(gamma_nll(a * jnp.asarray(g), m, sigma, k_eff)))
    rng = np.random.default_rng(0)
    t = np.arange((k - 1) * hop + n) / rate
    est = []
    for _ in range(200):
        x = np.cos(2 * np.pi * b * rate / n * t + rng.uniform(0, 2 * np.pi))
        m = jnp.asarray(welch_core(jnp.asarray(x + std * rng.normal(size=t.size)), n, hop, k))
        est.append(minimize_scalar(lambda a: float(nll(a, m[band])), bounds=(0, 3),
                                   method="bounded", options=dict(xatol=1e-7)).x)  # fmt: skip

    def se(segments, averages):
        mu = line_segments(np.array([b * rate / n]), {"c": jnp.asarray([1.0 + 0j])}, 0.0, rate,
                           n, hop, segments, band)["c"]  # fmt: skip
        h, v, _ = welch_sandwich(
            np.asarray(mu)[None],
            g[None, :, None],
            np.full((1, 5), sigma),
            band,
            n,
            hop,
            averages,
            effective_averages(n, hop, averages),
        )
        return float(np.sqrt(v[0, 0]) / h[0, 0]), float(1 / np.sqrt(h[0, 0]))  # fmt: skip

    sandwich, fisher = se(k, k)
    assert sandwich == pytest.approx(np.std(est), rel=0.12), (sandwich, np.std(est))
    assert fisher < 0.8 * np.std(est)
    assert se(24, 119)[0] == pytest.approx(se(119, 119)[0], rel=0.05)


STUDY = """
title = "the 15-ball pair, a long record, the tachometer 0.75 % off"
[bearings.b]
n_balls = 15
ball_diameter_mm = 11.112
pitch_diameter_mm = 62.0
inner_groove_radius_mm = 5.77824
outer_groove_radius_mm = 5.88936
diametral_clearance_mm = 0.12
[rotor]
mass_kg = 2.0
transverse_inertia_kg_m2 = 2e-2
polar_inertia_kg_m2 = 1e-3
[spindle]
bearings = ["b", "b"]
positions_mm = [-60.0, 60.0]
arrangement = "face_to_face"
speed_rpm = 20150.0
preload_n = 500.0
[[waviness]]
bearing = 0
component = "inner_radial"
orders = [16]
amplitude_um = [1.2]
phase_deg = [0.0]
[[waviness]]
bearing = 0
component = "outer_radial"
orders = [14]
amplitude_um = [0.3]
phase_deg = [0.0]
[measured]
file = "record.npz"
segment_s = 0.05
overlap = 0.5
[identification]
method = "spectral"
transient_s = 0.05
[identification.exclude]
shaft_orders = [1.0]
[identification.nuisance]
speed = 0.01
[identification.posterior]
draws = 200
warmup = 150
chains = 2
[[identification.unknowns]]
bearing = 0
component = "inner_radial"
order = 16
[[identification.unknowns]]
bearing = 0
component = "outer_radial"
order = 14
[output]
folder = "out"
"""


@pytest.mark.slow
def test_the_command_line_identifies_a_long_record_with_the_speed_as_a_nuisance(tmp_path):
    """`bearingjax identify` on a study file whose `[measured]` table makes a Welch spectrum
    of a 0.3 s record (a file of signals: the time solve at 20000 rpm with sensor noise and a
    1x line) and whose `[identification.nuisance]` fits the speed of a model prepared at
    20150 rpm: the amplitudes within 5 % and 3 standard errors, the speed found, in
    identification.json."""
    import json

    from bearingjax._cli import main
    from bearingjax._study import parse_config, tomllib

    study = parse_config(tomllib.loads(STUDY), "s.toml", base=tmp_path)
    true = bj.prepare(study.spindle.with_speed_rpm(20000.0), numerical_damping=1e-5)
    res = bj.simulate(true, waviness(*TRUTH), duration=0.3, transient=0.05, sample_rate=RATE,
                      rtol=1e-9, atol=1e-11)  # fmt: skip
    ch = res.channels()
    rng = np.random.default_rng(4)
    t = np.arange(int(0.3 * RATE)) / RATE
    sig = {}
    for k in CHANNELS:
        x = np.asarray(ch[k], float)
        top = np.max(np.abs(np.asarray(bj.internal.spectrum_core(x)))[4:])
        sig[k] = (x + NOISE[k] * rng.normal(size=x.size)
                  + top * np.sin(2 * np.pi * 20000.0 / 60 * t + 1.0))  # fmt: skip
    np.savez(tmp_path / "record.npz", sample_rate=RATE, **sig)
    (tmp_path / "s.toml").write_text(STUDY)
    assert main(["identify", str(tmp_path / "s.toml"), "--no-cache", "-q", "--no-plots"]) == 0
    d = json.loads((tmp_path / "out" / "identification.json").read_text())
    assert d["converged"] and d["misfit"] == "likelihood" and d["method"] == "spectral"
    for u, tv in zip(d["unknowns"], TRUTH):
        err = abs(u["value_si"] - tv)
        assert err < 0.05 * tv and err < 3 * u["standard_error_si"], d["unknowns"]
    sp = d["nuisance"]["speed"]
    assert abs(sp["speed_rpm"] - 20000.0) < max(3 * sp["standard_error"] * 20150.0, 2.0), sp
    assert max(d["time_check"]["difference"].values()) < 0.01
    # the NUTS posterior after the fit ([identification.posterior]): the amplitudes and the
    # speed, chains mixed, intervals as wide as the Gauss-Newton ones (a near-Gaussian case)
    p = json.loads((tmp_path / "out" / "posterior.json").read_text())
    assert p["converged"] and p["adjusted"] and p["chains"] == 2 and p["draws"] == 200
    assert [r["kind"] for r in p["parameters"]] == ["amplitude", "amplitude", "speed"]
    for r, tv in zip(p["parameters"], TRUTH):
        lo, hi = r["interval_95_si"]
        glo, ghi = r["gauss_newton_95_si"]
        assert lo < tv < hi and (hi - lo) == pytest.approx(ghi - glo, rel=0.25), p
