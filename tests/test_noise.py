"""The noise model of identification: the floor, the lines the model lacks, the Rice likelihood
and the standard errors' sandwich, checked against the statistics they claim (no simulation)."""

import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.signal import lfilter

import bearingjax as bj
from bearingjax._identify.noise import (
    band_sandwich,
    rice_curvature,
    rice_grad,
    rice_nll,
    rice_reference,
    rice_residual,
    unit_noise,
)

RATE, N = 10_000.0, 4000  # 0.4 s, 2.5 Hz bins


@pytest.fixture(scope="module")
def model(paper_spindle):
    return bj.prepare(paper_spindle)


def _bin_sigma(std, n=N):
    """sigma per real component of a Hann bin of white noise of `std` per sample."""
    w = 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)
    return std * np.sqrt(0.5 * (2 / w.sum()) ** 2 * np.sum(w**2))


def test_unit_noise_has_the_hann_correlation():
    z = unit_noise(N, 300, seed=1)[:, 20:-20]
    assert np.mean(np.abs(z) ** 2) / 2 == pytest.approx(1.0, rel=0.02)
    lag = lambda k: np.mean(z[:, :-k] * np.conj(z[:, k:])).real / 2  # noqa: E731
    assert lag(1) == pytest.approx(-2 / 3, abs=0.02) and lag(2) == pytest.approx(1 / 6, abs=0.02)
    assert abs(lag(3)) < 0.02


def test_floor_follows_a_coloured_noise_and_finds_the_lines_the_model_lacks(model):
    rng = np.random.default_rng(0)
    t = np.arange(N) / RATE
    white, red = rng.normal(size=N), rng.normal(size=N)
    alpha = 0.9  # a first-order low-pass: the floor falls 20x from 0 to 5 kHz
    x = 1e-3 * white + 1e-3 * lfilter([1.0], [1.0, -alpha], red)
    x += 0.05 * np.sin(2 * np.pi * 1234.5 * t)  # a line no waviness predicts
    x += 0.05 * np.sin(2 * np.pi * 100.0 * t)  # mains 2x (declared)
    meas = bj.MeasuredSpectrum.from_signals({"Fz[0]": x}, RATE, is_complex=False)
    f = meas.frequencies
    nf = bj.estimate_noise(meas, model, (None, None), bj.Exclusions(mains=50.0))
    omega = 2 * np.pi * f / RATE
    true = _bin_sigma(1e-3) * np.sqrt(1 + 1 / np.abs(1 - alpha * np.exp(-1j * omega)) ** 2)
    sel = f > 50
    ratio = nf.sigma["Fz[0]"][sel] / true[sel]
    assert np.median(ratio) == pytest.approx(1.0, abs=0.06)
    assert np.percentile(np.abs(ratio - 1), 95) < 0.3  # a running median of 48 bins
    found = [fl for fl, ch, snr in nf.lines]
    assert any(abs(fl - 1234.5) < 2 * meas.resolution for fl in found), found
    assert len(found) <= 2  # no false alarms beyond the real line (and perhaps its lobe)
    assert nf.excluded[np.argmin(np.abs(f - 1234.5))] and nf.excluded[np.argmin(np.abs(f - 100))]
    assert not nf.floor_bins[nf.excluded].any()
    # given instead of estimated; refused by name where bad
    given = bj.estimate_noise(meas, model, (None, None), noise_floor={"Fz[0]": 2.0})
    assert given.given and np.all(given.sigma["Fz[0]"] == 2.0)
    with pytest.raises(ValueError, match=r"noise_floor\['Fz\[0\]'\] must be finite and > 0"):
        bj.estimate_noise(meas, model, (None, None), noise_floor={"Fz[0]": -1.0})
    with pytest.raises(ValueError, match="mains must be a frequency"):
        bj.Exclusions(mains=-50)
    with pytest.raises(ValueError, match="shaft_orders must be > 0"):
        bj.Exclusions(shaft_orders=(0,))


def test_exclusions_name_the_shaft_orders(model):
    from bearingjax._frequencies import line_contexts

    got = bj.Exclusions(shaft_orders=(1, 2), mains=60.0, mains_harmonics=3).declared(model)
    f_s = float(line_contexts(model)[0].shaft_frequency)
    assert f_s == pytest.approx(float(model.spindle.speed) / (2 * np.pi), rel=1e-12)
    np.testing.assert_allclose(got, [f_s, 2 * f_s, 60, 120, 180])


def test_rice_likelihood_is_the_density_it_claims():
    rng = np.random.default_rng(3)
    for a_true in (0.0, 0.5, 2.0, 8.0):  # SNR from nothing to 18 dB per bin
        m = np.abs(a_true + rng.normal(size=40_000) + 1j * rng.normal(size=40_000))
        s = np.ones_like(m)
        # the score has zero mean and its variance is the expected curvature (information)
        gp = np.asarray(rice_grad(np.full_like(m, a_true), m, s))
        gpp = np.asarray(rice_curvature(np.full_like(m, a_true), m, s))
        assert abs(np.mean(gp)) < 4 * np.std(gp) / np.sqrt(m.size) + 1e-12
        if a_true > 0:
            assert np.mean(gp**2) == pytest.approx(np.mean(gpp), rel=0.03)
    # a bin at the noise floor says almost nothing about a line under it
    info = lambda a: float(  # noqa: E731
        np.mean(
            rice_curvature(a, np.abs(a + rng.normal(size=20000) + 1j * rng.normal(size=20000)), 1)
        )
    )
    assert info(0.2) < 0.05 and info(10.0) == pytest.approx(1.0, rel=0.02)

    m = np.array([0.5, 1.0, 1.5, 3.0, 10.0])
    sig = np.ones(5)
    a_ref, g_ref, c_ref = rice_reference(m, sig)
    assert np.all(a_ref[:2] == 0) and np.all(a_ref[2:] > 0)  # m <= sqrt(2) sigma: a* = 0
    np.testing.assert_allclose(np.asarray(rice_grad(a_ref[2:], m[2:], sig[2:])), 0, atol=1e-9)
    a = jnp.linspace(0.0, 12.0, 49)[:, None]
    r = rice_residual(a, m, sig, a_ref, g_ref, c_ref)
    dev = 2 * (rice_nll(a, m, sig) - g_ref)
    np.testing.assert_allclose(np.asarray(r) ** 2, np.asarray(dev), rtol=1e-9, atol=1e-12)
    assert np.all(np.sign(np.asarray(r))[np.asarray(a - a_ref) > 1e-3] == 1)
    # smooth through a = a* (its slope there is sqrt(g''(a*)))
    import jax

    slope = jax.vmap(jax.grad(rice_residual))(jnp.asarray(a_ref), m, sig, a_ref, g_ref, c_ref)
    np.testing.assert_allclose(np.asarray(slope), np.sqrt(c_ref), rtol=1e-6)


def test_sandwich_standard_error_is_the_scatter_of_the_estimate():
    """One line under Hann on 9 bins, its amplitude fitted by maximum Rice likelihood over many
    noise draws: the scatter of the estimates is the sandwich's standard error (within 10 %);
    bins taken as independent would be 30 % low."""
    n = 400
    k0 = 100.3  # between bins
    t = np.arange(n)
    from bearingjax._identify.measured import _spectrum_jnp

    shape = np.asarray(_spectrum_jnp(np.cos(2 * np.pi * k0 * t / n)))
    band = np.arange(96, 105)
    template = shape[band]
    z = unit_noise(n, 1500, seed=7)[:, band]
    # (at 3 sigma the estimate's scatter is 20 % above the sandwich: the Rice estimate is no
    # longer near-linear in the noise, the case for a posterior rather than a curvature)
    for amp in (12.0, 6.0):  # the peak bin 12 and 6 sigma
        s = amp * template
        sig = np.ones(band.size)

        def fit(m):
            nll = lambda A: float(np.sum(rice_nll(A * np.abs(template), m, sig)))  # noqa: E731
            return minimize_scalar(nll, bounds=(0.0, 5 * amp), method="bounded").x

        est = np.array([fit(np.abs(s + z[j])) for j in range(600)])
        h, v, h_c = band_sandwich(s[None], template[None, :, None], sig[None], band, False, n)
        se = float(np.sqrt(v[0, 0]) / h[0, 0])
        naive = float(1 / np.sqrt(h[0, 0]))
        assert np.std(est) == pytest.approx(se, rel=0.1), (amp, np.std(est), se, naive)
        assert abs(naive / se - 1) > 0.1
        assert h_c.shape == (1, 1, 1) and h_c[0, 0, 0] == pytest.approx(h[0, 0])
        assert abs(np.mean(est) - amp) < 3 * se / np.sqrt(est.size) + 0.02 * se
