"""Identification of waviness from spectra: refusals and what the data cannot say (fast, no
simulation), and small twin experiments (slow)."""

import dataclasses
import time

import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj
from bearingjax._identify import misfit as _misfit
from bearingjax._identify.identifiability import inseparable, noise_floor, unseen
from bearingjax._identify.misfit import make_problem, residual_parts
from bearingjax._identify.optimisers import check_start
from bearingjax._results import RESULTS, SolverError

DUR, TR, RATE = 0.016, 0.004, 6000.0
FAST = dict(rtol=1e-6, atol=1e-8, progress=False)
# the twins below carry relative (multiplicative) noise per bin: the log misfit is theirs
LOG = dict(FAST, misfit="log")
CASE1 = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]


@pytest.fixture(scope="module")
def model(paper_spindle):
    return bj.prepare(paper_spindle)


@pytest.fixture(scope="module")
def setup(model):
    truth = bj.presets.jang_jeong_2004_case(1)
    res = bj.simulate(model, truth, duration=DUR, transient=TR, sample_rate=RATE)
    ch = res.channels()
    sig = {k: np.asarray(ch[k]) for k in ("Fz[0]", "Fz[1]")}
    return model, truth, sig


@pytest.fixture
def no_simulation(monkeypatch):
    """Fail the test if identification traces a simulation (nothing compiled)."""

    def refuse(*a, **k):
        raise AssertionError("a simulation was traced")

    monkeypatch.setattr(_misfit, "simulate", refuse)


def _wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle)))


def _noisy(meas, noise, seed):
    rng = np.random.default_rng(seed)
    ch = {k: v * (1 + noise * rng.normal(size=v.shape)) for k, v in meas.channels.items()}
    return dataclasses.replace(meas, channels=ch)


def _synthetic(model, truth, duration=0.1, fmax=500.0, rate=10_000.0, seed=0):
    """A magnitude spectrum of Rayleigh noise (unit median scale) on a grid to `fmax`."""
    f = np.arange(int(round(fmax * duration)) + 1) / duration
    rng = np.random.default_rng(seed)
    ch = {"Fz[0]": np.abs(rng.normal(size=f.size) + 1j * rng.normal(size=f.size))}
    return bj.MeasuredSpectrum(f, ch, False, sample_rate=rate)


# --- fast: no simulation ------------------------------------------------------------------


def test_measured_spectrum_validation_and_files(tmp_path):
    f = np.arange(16) * 10.0
    with pytest.raises(ValueError, match="uniform grid"):
        bj.MeasuredSpectrum(f**1.01, {"x": np.ones(16)}, False)
    with pytest.raises(ValueError, match="NaN"):
        bj.MeasuredSpectrum(f, {"x": np.full(16, np.nan)}, False)
    with pytest.raises(ValueError, match="shape"):
        bj.MeasuredSpectrum(f, {"x": np.ones(5)}, False)
    m = bj.MeasuredSpectrum(f, {"Fz[0]": np.arange(16.0) + 1j}, True, {"Fz[0]": "N"}, 1000.0)
    m.save_npz(tmp_path / "m.npz")
    back = bj.MeasuredSpectrum.load_npz(
        tmp_path / "m.npz", channels=["Fz[0]"], units={"Fz[0]": "N"}
    )
    np.testing.assert_allclose(back.channels["Fz[0]"], m.channels["Fz[0]"])
    assert back.sample_rate == 1000.0 and back.n_samples == 100
    with pytest.raises(ValueError, match="missing channels"):
        bj.MeasuredSpectrum.load_npz(tmp_path / "m.npz", channels=["x"])
    with pytest.raises(ValueError, match="expected 'kN'"):
        bj.MeasuredSpectrum.load_npz(tmp_path / "m.npz", units={"Fz[0]": "kN"})
    csv = tmp_path / "m.csv"
    csv.write_text("frequency_hz,x,x_imag\n" + "\n".join(f"{v},{i},{-i}" for i, v in enumerate(f)))
    c = bj.MeasuredSpectrum.load_csv(csv, sample_rate=400.0)  # no metadata: the caller's rate
    assert c.is_complex and c.channels["x"][3] == 3 - 3j and c.n_samples == 40
    m.save_csv(tmp_path / "round.csv")
    back = bj.MeasuredSpectrum.load_csv(tmp_path / "round.csv")
    assert back.is_complex and np.array_equal(back.channels["Fz[0]"], m.channels["Fz[0]"])
    assert back.sample_rate == 1000.0 and back.units == {"Fz[0]": "N"}
    np.testing.assert_array_equal(back.frequencies, m.frequencies)
    m.magnitude().save_csv(tmp_path / "mag.csv")
    mag = bj.MeasuredSpectrum.load_csv(tmp_path / "mag.csv")
    assert not mag.is_complex and mag.sample_rate == 1000.0
    with pytest.raises(ValueError, match="first column"):
        (tmp_path / "bad.csv").write_text("f,x\n0,1\n")
        bj.MeasuredSpectrum.load_csv(tmp_path / "bad.csv", sample_rate=10.0)


def test_sample_rate_from_metadata_never_from_the_last_bin(tmp_path, model):
    # An analyser's export: 10 Hz bins to 500 Hz of a record sampled at 10 kHz (1000 samples).
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    pb = make_problem(model, meas, truth, CASE1[:1], CASE1[:1], TR, 2.0, 1e-3, 1e-6, 1e-8)
    assert (pb.rate, pb.n, pb.n_bins) == (10_000.0, 1000, 51)  # not 1000 Hz, 100 samples
    # missing: the loaders and identify refuse (nothing guessed)
    bare = dataclasses.replace(meas, sample_rate=None)
    bare.save_csv(tmp_path / "bare.csv")
    bare.save_npz(tmp_path / "bare.npz")
    for load in (bj.MeasuredSpectrum.load_csv, bj.MeasuredSpectrum.load_npz):
        path = tmp_path / f"bare.{'csv' if 'csv' in load.__name__ else 'npz'}"
        with pytest.raises(ValueError, match="no sample rate in the file"):
            load(path)
        assert load(path, sample_rate=10_000).n_samples == 1000
    with pytest.raises(ValueError, match="sample rate of the measured spectrum is unknown"):
        bj.identify(model, bare, CASE1, truth, **FAST)
    assert (
        make_problem(
            model, bare, truth, CASE1[:1], CASE1[:1], TR, 2.0, 1e-3, 1e-6, 1e-8, sample_rate=10_000
        ).n
        == 1000
    )
    with pytest.raises(ValueError, match="contradicts"):
        meas.record(8000.0)
    with pytest.raises(ValueError, match="above Nyquist"):
        dataclasses.replace(meas, sample_rate=800.0)
    with pytest.raises(ValueError, match="whole number"):
        dataclasses.replace(meas, sample_rate=10_005.0)
    with pytest.raises(ValueError, match="sample_rate"):
        bj.MeasuredSpectrum.from_signals({"x": np.ones(8)}, None)


def test_implausible_starts_refused_before_compiling(model, no_simulation):
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="starting amplitudes look like micrometres; give metres"):
        bj.identify(model, meas, CASE1, truth, initial=[1.5, 0.5], **FAST)
    with pytest.raises(ValueError, match="NaN or inf starting values"):
        bj.identify(model, meas, CASE1, truth, initial=[np.nan, 1e-6], **FAST)
    with pytest.raises(ValueError, match="NaN or inf starting values"):
        bj.identify(model, meas, CASE1[:1], truth, initial=[np.inf], **FAST)
    with pytest.raises(ValueError, match="must be > 0 m"):
        bj.identify(model, meas, CASE1, truth, initial=[-1e-6, 1e-6], **FAST)
    um = (bj.Waviness(16, balls=bj.BallWaviness.uniform(16, 2, 1.0)), truth[1])
    with pytest.raises(ValueError, match="look like micrometres"):
        bj.identify(model, meas, CASE1[:1], um, **FAST)
    assert time.perf_counter() - t0 < 10.0


def test_unseen_unknowns_are_held_not_fitted(model, no_simulation):
    # 10 Hz bins to 500 Hz, noise only: the right inner race l=16 makes lines at 1412 and
    # 2824 Hz (outside); the left balls' l=2 makes the cage lines 78 and 157 Hz (inside) that
    # stand no higher than the noise. Neither can be identified: both held, nothing simulated.
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    out = bj.identify(model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], **FAST)
    assert not out.identifiable.any() and np.all(np.isnan(out.standard_errors))
    np.testing.assert_array_equal(out.values, [1.5e-6, 0.5e-6])
    assert out.fitted is None and out.evaluations == 0 and out.result == RESULTS.successful
    assert any("outside" not in n and "noise floor" in n for n in out.notes if "balls" in n)
    assert any("1412" in n and "inside the measured band" in n for n in out.notes)
    plt = pytest.importorskip("matplotlib.pyplot")
    plt.close(out.plot("Fz[0]", fmax=500.0))  # measured only: nothing was simulated
    # the same lines standing 100x above the noise are seen
    f = meas.frequencies
    strong = {"Fz[0]": meas.channels["Fz[0]"] + 100.0 * (np.abs(f - 78.4) < 6)}
    loud = dataclasses.replace(meas, channels=strong)
    assert unseen(model, loud, CASE1, truth, 2.0).keys() == {1}
    floor = noise_floor(meas, model, truth)["Fz[0]"]  # one value per bin
    assert floor.shape == f.shape
    assert 0.8 < np.median(floor) / (np.sqrt(2 * np.log(2))) < 1.25  # median of unit Rayleigh


def test_check_start_refuses_units_and_a_misfit_that_cannot_move(model):
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    pb = make_problem(model, meas, truth, CASE1[:1], CASE1[:1], TR, 2.0, 1e-3, 1e-6, 1e-8)
    data = np.asarray(meas.channels["Fz[0]"])
    jac = np.ones((1, 3, 1))
    for plausible in (0.1, 0.5, 2.0, 10.0):  # starts up to 10x off pass
        check_start(pb, np.array([0.1]), (data[None] * plausible,), jac)
    with pytest.raises(ValueError, match="measured spectrum is 1e\\+03x the model's.*units"):
        check_start(pb, np.array([0.1]), (data[None] / 1000.0,), jac)
    with pytest.raises(ValueError, match="0.001x the model's"):
        check_start(pb, np.array([0.1]), (data[None] * 1000.0,), jac)
    with pytest.raises(ValueError, match="cannot move"):
        check_start(pb, np.array([0.1]), (data[None],), np.zeros((1, 3, 1)))
    with pytest.raises(ValueError, match="NaN or inf"):
        check_start(pb, np.array([0.1]), (data[None],), np.full((1, 3, 1), np.nan))
    with pytest.raises(SolverError, match="fails at every starting point") as e:
        check_start(pb, np.array([np.inf]), (data[None],), jac)
    assert e.value.result == RESULTS.nonfinite_value


def test_identify_input_errors(model):
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    unk = [bj.Unknown(0, "balls", 2)]
    with pytest.raises(ValueError, match="not model channels"):
        bj.identify(
            model,
            dataclasses.replace(meas, channels={"Fq[7]": meas.channels["Fz[0]"]}),
            unk,
            truth,
            **FAST,
        )
    with pytest.raises(ValueError, match="initial: 1 values"):
        bj.identify(model, meas, unk, truth, initial=[1e-6, 2e-6], **FAST)
    with pytest.raises(ValueError, match="bearing must be in 0..1"):
        bj.identify(model, meas, [bj.Unknown(2, "balls", 2)], truth, **FAST)
    with pytest.raises(ValueError, match="optimiser must be"):
        bj.identify(model, meas, unk, truth, optimiser="newton", **FAST)
    with pytest.raises(ValueError, match="misfit must be"):
        bj.identify(model, meas, unk, truth, amplitude="dB", **FAST)
    with pytest.raises(ValueError, match="order 3 is not in the template"):
        bj.identify(model, meas, [bj.Unknown(0, "balls", 3)], truth, **FAST)
    with pytest.raises(ValueError, match="component must be one of"):
        bj.Unknown(0, "cage", 2)


def test_misfit_forms(model):
    """The band residuals of each misfit form, on synthetic spectra (no simulation)."""
    truth = bj.presets.jang_jeong_2004_case(1)
    unk = [bj.Unknown(0, "balls", 2)]
    rng = np.random.default_rng(1)
    f = np.arange(49) * 62.5
    lines = sum(np.exp(-0.5 * ((f - fl) / 40.0) ** 2) for fl in (952.8, 1031.2, 1109.7))
    z = (lines + 1e-3 * rng.normal(size=f.size)) * np.exp(1j * rng.uniform(-3, 3, f.size))
    meas = bj.MeasuredSpectrum(f, {"Fz[0]": z, "Fz[1]": 0.3 * z[::-1]}, True, sample_rate=RATE)
    for form in ("log", "linear", "complex"):
        m = meas if form == "complex" else meas.magnitude()
        pb = make_problem(
            model,
            m,
            truth,
            unk,
            unk,
            TR,
            2.0,
            1e-3,
            1e-6,
            1e-8,
            "log" if form == "complex" else form,
        )
        data = [np.asarray(m.channels[k]) for k in pb.names]
        model_sp = tuple(jnp.asarray(1.1 * d) for d in data)  # 10 % too strong everywhere
        band, broad = (np.asarray(a) for a in residual_parts(model_sp, pb))
        idx = np.asarray(pb.band)
        rel = np.concatenate([np.abs(d[idx]) / float(sc) for d, sc in zip(data, pb.scale)])
        if form == "log":
            strong = rel > 0.1  # far above the -60 dB floor
            assert strong.sum() >= 4
            np.testing.assert_allclose(band[strong], np.log(1.1), rtol=2e-2)
            assert np.all(band >= 0) and np.all(band <= np.log(1.1) + 1e-12)
        elif form == "linear":
            np.testing.assert_allclose(band, 0.1 * rel, rtol=1e-12)
        else:
            re_im = np.concatenate(
                [
                    np.concatenate([np.real(d[idx]), np.imag(d[idx])]) / float(sc)
                    for d, sc in zip(data, pb.scale)
                ]
            )
            np.testing.assert_allclose(band, 0.1 * re_im, rtol=1e-10, atol=1e-14)
        assert band.size == pb.band_size
        full = np.concatenate([np.abs(d) / float(s) for d, s in zip(data, pb.broad_scale)])
        np.testing.assert_allclose(broad, 0.1 * full, rtol=1e-12)


def test_shared_lines_decide_phase_observability(model):
    from bearingjax._identify.identifiability import active_components, shares_lines

    f = np.arange(2049) * 5.0
    case1 = bj.presets.jang_jeong_2004_case(1)
    alone = bj.Unknown(1, "inner_radial", 16, "phase")
    assert not shares_lines(model, case1, alone, active_components(case1), f, 10.0)
    # one ball's phase: the other balls' waviness of the same order makes the same lines
    one_ball = bj.Unknown(0, "balls", 2, "phase", ball=3)
    assert shares_lines(model, case1, one_ball, active_components(case1), f, 10.0)
    # radial and axial waviness of the same order on the same race share their lines
    both = (
        case1[0],
        bj.Waviness(
            16,
            inner_radial=bj.RaceWaviness.single(16, 1e-6),
            inner_axial=bj.RaceWaviness.single(16, 0.5e-6),
        ),
    )
    assert shares_lines(model, both, alone, active_components(both), f, 10.0)


def test_inseparable_parameters_are_named():
    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 50))
    # columns 0 and 2 act on the data in the same way (2x apart): only their sum is identified
    jac = np.stack([a, b, 2.0 * a, c], axis=1)
    assert list(inseparable(jac.T @ jac)) == [0, 2]
    assert inseparable(np.stack([a, b, c], axis=1).T @ np.stack([a, b, c], axis=1)).size == 0


# --- slow: twin experiments (simulations, compiled misfits) ------------------------------


@pytest.mark.slow
def test_twin_case1_amplitudes_from_magnitude_spectra(setup):
    model, truth, sig = setup
    clean = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    meas = _noisy(clean, 0.01, 0)
    out = bj.identify(model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST)
    np.testing.assert_allclose(out.values, [1e-6, 1e-6], rtol=0.02)
    assert out.converged and np.all(out.identifiable) and out.result == RESULTS.successful
    assert np.all(np.isfinite(out.standard_errors)) and np.all(out.standard_errors > 0)
    assert out.loss_history[-1] < 1e-2 * out.loss_history[0]
    assert out.lines and all(0 < f < meas.frequencies[-1] for f, _ in out.lines)

    # Standard errors follow the noise: the same noise pattern 4x stronger gives 4x the
    # standard errors (same structure, so the compiled programs are reused).
    out4 = bj.identify(
        model, _noisy(clean, 0.04, 0), CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST
    )
    np.testing.assert_allclose(out4.values, [1e-6, 1e-6], rtol=0.08)
    np.testing.assert_allclose(out4.standard_errors / out.standard_errors, 4.0, rtol=0.15)

    # One iteration is not enough: throw=True raises with the code, throw=False returns it.
    with pytest.raises(SolverError, match="did not|stopped before") as e:
        bj.identify(
            model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, steps=1, **FAST
        )
    assert e.value.result == RESULTS.identification_not_converged
    one = bj.identify(
        model,
        meas,
        CASE1,
        truth,
        initial=[1.5e-6, 0.5e-6],
        transient=TR,
        steps=1,
        throw=False,
        **FAST,
    )
    assert one.result == RESULTS.identification_not_converged and not one.converged
    assert one.iterations == 1 and one.loss < out.loss_history[0]

    # The spectrum in mN, not N: refused at the first evaluation, naming units.
    milli = dataclasses.replace(meas, channels={k: 1e3 * v for k, v in meas.channels.items()})
    with pytest.raises(ValueError, match=r"measured spectrum is [\d.]+e\+03x the model's.*units"):
        bj.identify(model, milli, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST)


@pytest.mark.slow
def test_export_below_nyquist_uses_its_sample_rate(setup):
    # The same record exported to 2 kHz only (Nyquist 3 kHz): modelled at 6 kHz, as it was
    # sampled, not at twice the last bin. Both unknowns' principal lines are below 2 kHz.
    model, truth, sig = setup
    full = _noisy(bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False), 0.01, 0)
    keep = full.frequencies <= 2000.0
    cut = bj.MeasuredSpectrum(
        full.frequencies[keep],
        {k: v[keep] for k, v in full.channels.items()},
        False,
        sample_rate=RATE,
    )
    out = bj.identify(model, cut, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST)
    np.testing.assert_allclose(out.values, [1e-6, 1e-6], rtol=0.03)
    assert out.fitted.frequencies[-1] == 2000.0 and np.all(out.identifiable)


@pytest.mark.slow
def test_relative_phase_from_complex_spectrum(setup):
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(0, "balls", 2, "phase"), bj.Unknown(1, "inner_radial", 16, "phase")]
    true = np.array([np.mean(np.asarray(truth[0].balls.phases)[:, 0]), 0.0])
    out = bj.identify(model, meas, unk, truth, initial=true + [0.4, -0.5], transient=TR, **FAST)
    rel = np.angle(np.exp(1j * ((out.values[1] - out.values[0]) - (true[1] - true[0]))))
    assert abs(np.degrees(rel)) < 5.0
    assert np.all(out.identifiable) and np.all(out.standard_errors < np.radians(5))


@pytest.mark.slow
def test_optax_lbfgs_and_adam(setup):
    # The same structure as the relative-phase test: its Jacobian program is reused.
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(0, "balls", 2, "phase"), bj.Unknown(1, "inner_radial", 16, "phase")]
    true = np.array([np.mean(np.asarray(truth[0].balls.phases)[:, 0]), 0.0])
    lb = bj.identify(
        model, meas, unk, truth, initial=true + [0.3, -0.4], transient=TR, optimiser="lbfgs", **FAST
    )
    assert lb.converged
    np.testing.assert_allclose(np.degrees(_wrap(lb.values - true)), 0.0, atol=2.0)
    # Adam may use all 40 steps (its own criterion is rarely met): read the code, not raise.
    ad = bj.identify(
        model,
        meas,
        unk,
        truth,
        initial=true + [0.3, -0.4],
        transient=TR,
        optimiser="adam",
        steps=40,
        learning_rate=0.1,
        throw=False,
        **FAST,
    )
    np.testing.assert_allclose(np.degrees(_wrap(ad.values - true)), 0.0, atol=5.0)
    assert ad.loss_history[-1] < 0.05 * ad.loss_history[0]
    assert ad.converged == (ad.result == RESULTS.successful)


@pytest.mark.slow
def test_phase_not_identifiable_from_magnitude(setup):
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    unk = [bj.Unknown(1, "inner_radial", 16, "phase")]
    out = bj.identify(model, meas, unk, truth, initial=[0.6], transient=TR, **FAST)
    assert not out.identifiable[0] and np.isnan(out.standard_errors[0])
    assert out.values[0] == pytest.approx(0.6)  # held, not fitted
    assert any("magnitude spectrum" in n for n in out.notes)
    assert out.fitted.channels.keys() == meas.channels.keys()


@pytest.mark.slow
def test_zero_jacobian_start_refused(setup):
    # The phase of a component whose starting amplitude is zero: the misfit cannot move.
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    flat = (truth[0], bj.Waviness(16, inner_radial=bj.RaceWaviness.single(16, 0.0)))
    with pytest.raises(ValueError, match="cannot move"):
        bj.identify(
            model,
            meas,
            [bj.Unknown(1, "inner_radial", 16, "phase")],
            flat,
            initial=[0.3],
            transient=TR,
            **FAST,
        )


# --- the frequency-domain first pass (method="linear") ----------------------------------


def test_unknown_method_refused(model, no_simulation):
    meas = _synthetic(model, None)
    with pytest.raises(
        ValueError, match="method must be 'time', 'spectral' or 'linear', got 'fft'"
    ):
        bj.identify(model, meas, CASE1[1:], bj.presets.jang_jeong_2004_case(1), method="fft")


def test_nuisance_refusals_name_the_parameter(model, no_simulation):
    """A nuisance is refused by name before anything is compiled: sigmas out of range, a
    gain of a channel not measured, a fitted speed with the time solve (it needs the
    linearisation to move the lines), a misfit without a likelihood."""
    for kw, msg in (
        (dict(speed=0.0), r"speed = 0.0: give the relative standard deviation, in \(0, 0.2\]"),
        (dict(speed=0.5), r"in \(0, 0.2\]"),
        (dict(gains=-0.1), r"gains = -0.1"),
        (dict(gains={"x": 2.0}), r"gains\['x'\] = 2.0"),
        (dict(speed=0.01, search=-1), "search = -1"),
    ):
        with pytest.raises(ValueError, match=msg):
            bj.Nuisance(**kw)
    with pytest.raises(ValueError, match="not measured channels"):
        bj.Nuisance(gains={"Fx[9]": 0.1}).parameters(("Fz[0]",))
    truth = bj.presets.jang_jeong_2004_case(1)
    meas = _synthetic(model, truth)
    unk = [bj.Unknown(0, "balls", 2)]
    with pytest.raises(ValueError, match="nuisance speed needs method='spectral' or 'linear'"):
        bj.identify(model, meas, unk, truth, nuisance=bj.Nuisance(speed=0.01), **FAST)
    with pytest.raises(ValueError, match="nuisance preload needs method='spectral' or 'linear'"):
        bj.identify(model, meas, unk, truth, nuisance=bj.Nuisance(preload=0.2), **FAST)
    with pytest.raises(ValueError, match="need misfit='likelihood', got misfit='log'"):
        bj.identify(model, meas, unk, truth, nuisance=bj.Nuisance(gains=0.1), **LOG)
    with pytest.raises(ValueError, match="must be a bearingjax.Nuisance"):
        bj.identify(model, meas, unk, truth, nuisance={"speed": 0.01}, **FAST)


def test_speed_scaling_is_the_linearisation_at_the_new_speed(model):
    """The fit moves the speed through the kinematic scaling of the linearisation: scaled by
    1 % with the cage and spin exponents, the base speeds and the gyroscopic matrix are those
    of the spindle linearised at 1 % more speed (2e-5: the exponents are a first derivative; the
    fit moves the speed by under 0.1 % from the model the search prepared), and the
    first-order lines differ by what the operating point's change leaves: of first order in
    the speed's change (2.2 % of the strongest line at 1 % on the paper's spindle, 10x less at
    0.1 %; hence the model is prepared again at the speed the search finds, and the fit's
    scaling spans under 0.1 %)."""
    from bearingjax._identify.nuisance import relinearised, scale_speed, speed_exponents

    lin = bj.linearise(model)
    exps = speed_exponents(lin, model)
    _, exact = relinearised(lin, model, 1.01)
    scaled = scale_speed(lin, 1.01, exps)
    assert np.asarray(exps[0]) != pytest.approx(1.0, abs=1e-3)  # centrifugal: not proportional
    np.testing.assert_allclose(scaled.base_speeds(), exact.base_speeds(), rtol=5e-5)
    np.testing.assert_allclose(scaled.gyro, exact.gyro, rtol=1e-12, atol=0)
    plain = scale_speed(lin, 1.01)  # without the exponents the cage is off by far more
    err = np.max(np.abs(plain.base_speeds() - exact.base_speeds()) / exact.base_speeds()[0])
    assert err > 1e-4
    truth = bj.presets.jang_jeong_2004_case(1)
    errs = []
    for f in (1.01, 1.001):
        _, exact = relinearised(lin, model, f)
        a = bj.linear_response(scale_speed(lin, f, exps), truth)
        b = bj.linear_response(exact, truth)
        np.testing.assert_allclose(a.frequencies, b.frequencies, rtol=5e-5)
        errs.append(float(np.max(np.abs(a.loads - b.loads)) / np.max(np.abs(b.loads))))
    assert 1e-3 < errs[0] < 5e-2
    assert errs[1] == pytest.approx(errs[0] / 10, rel=0.1)


def test_preload_interpolation_is_the_linearisation_at_the_new_preload(model):
    """The preload nuisance moves the linearisation along its derivative in the preload's
    logarithm: at 2 % more preload the first-order lines are those of the spindle prepared
    there to second order in the change (1.3e-3 of the strongest line on the paper's spindle,
    against 1.6e-2 held; the fit then prepares the model at the preload found), and the cage
    speed moves with it."""
    from bearingjax._identify.nuisance import preload_slope, relinearised, with_preload

    lin = bj.linearise(model)
    slope = preload_slope(lin, model)
    _, exact = relinearised(lin, model, 1.0, 1.02)
    moved = with_preload(lin, 1.02, slope)
    truth = bj.presets.jang_jeong_2004_case(1)
    a, b = bj.linear_response(moved, truth), bj.linear_response(exact, truth)
    c = bj.linear_response(lin, truth)
    top = np.max(np.abs(b.loads))
    moved_err = np.max(np.abs(a.loads - b.loads)) / top
    held_err = np.max(np.abs(c.loads - b.loads)) / top
    assert moved_err < 3e-3 and held_err > 1e-2 and moved_err < 0.2 * held_err
    moved_c = np.max(np.abs(moved.cage_speed - exact.cage_speed) / exact.cage_speed)
    held_c = np.max(np.abs(lin.cage_speed - exact.cage_speed) / exact.cage_speed)
    assert moved_c < 1e-4 and moved_c < 0.1 * held_c


def test_damping_factor_is_the_model_prepared_with_that_damping(paper_spindle, model):
    """The damping nuisance scales the linearisation's damping matrix: exactly the spindle
    prepared with that much damping (damping moves no operating point), line for line."""
    from bearingjax._identify.nuisance import scale_damping

    extra = bj.modal_damping(paper_spindle, 0.02)
    damped = bj.prepare(paper_spindle, damping=extra)
    more = bj.prepare(paper_spindle, numerical_damping=1.5e-5, damping=1.5 * extra)
    truth = bj.presets.jang_jeong_2004_case(1)
    a = bj.linear_response(scale_damping(bj.linearise(damped), 1.5), truth)
    b = bj.linear_response(bj.linearise(more), truth)
    np.testing.assert_allclose(a.loads, b.loads, rtol=0, atol=1e-9 * np.max(np.abs(b.loads)))
    c = bj.linear_response(bj.linearise(damped), truth)
    assert np.max(np.abs(c.loads - b.loads)) > 1e-4 * np.max(np.abs(b.loads))  # it matters


@pytest.mark.slow  # 40 s, nearly all of it compiling the linear misfit and its Jacobian
def test_linear_method_twin_without_time_stepping(model, no_simulation):
    # A measurement made by the linear path itself: the linear identification recovers the
    # amplitudes it was made with, without tracing a single simulation (no_simulation).
    truth = bj.presets.jang_jeong_2004_case(1, amplitude=0.1e-6)  # the linear path's ground
    resp = bj.linear_response(model, truth)
    ts = TR + np.arange(int(round(DUR * RATE))) / RATE
    sig = {k: np.asarray(v) for k, v in resp.signals(ts).items() if k in ("Fz[0]", "Fz[1]")}
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    true_values = _misfit.template_values(truth, CASE1)
    out = bj.identify(
        model, meas, CASE1, truth, initial=true_values * [1.5, 0.5], transient=TR,
        method="linear", **FAST,
    )  # fmt: skip
    assert out.method == "linear" and out.converged
    np.testing.assert_allclose(out.values, true_values, rtol=1e-4)
    assert np.all(out.identifiable) and np.all(out.standard_errors > 0)


@pytest.mark.slow
def test_spectral_method_fits_a_time_solve_record(setup):
    # Case 1 (1 um) measured by the time solve, 1 % noise, fitted by the spectral engine (log
    # misfit, second-order lines included, no time stepping) from 50 % off: within 2 %.
    model, truth, sig = setup
    meas = _noisy(bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False), 0.01, 0)
    out = bj.identify(model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR,
                      method="spectral", **FAST)  # fmt: skip
    assert out.converged and out.method == "spectral"
    np.testing.assert_allclose(out.values, [1e-6, 1e-6], rtol=0.02)
    # The final check by the time solve at the fitted values: its band spectra are the engine's
    # within a few percent (1 um: the series residual is about 0.1), and it explains the record
    # (made by the time solve from rest: its start-up transient is in the record, not in the
    # engine's steady state) better than the engine did (measured: loss 2.1e-5 against 5.0e-3).
    chk = out.check
    assert chk["method"] == "time" and set(chk["difference"]) == set(meas.channels)
    assert max(chk["difference"].values()) < 0.05, chk["difference"]
    assert chk["loss"] < 0.1 * chk["fit_loss"], (chk["loss"], chk["fit_loss"])
    print(f"spectral fit {out.iterations} iterations, values {out.values}")


@pytest.mark.slow
def test_linear_first_pass_then_time_solve_refinement(setup):
    # Case 1 (1 um) measured by the time solve, 1 % noise. The linear pass (absolute-amplitude
    # misfit by default: the strong first-order lines decide) lands within 2 % (measured
    # 0.4 %); the time solve started there lands where it lands from the far start, in fewer
    # iterations (measured 1 against 3).
    model, truth, sig = setup
    meas = _noisy(bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False), 0.01, 0)
    t0 = time.perf_counter()
    first = bj.identify(model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR,
                        method="linear", **FAST)  # fmt: skip
    t_first = time.perf_counter() - t0
    assert first.converged and first.method == "linear"
    np.testing.assert_allclose(first.values, [1e-6, 1e-6], rtol=0.02)
    refined = bj.identify(model, meas, CASE1, truth, initial=first.values, transient=TR, **FAST)
    assert refined.converged and refined.method == "time"
    np.testing.assert_allclose(refined.values, [1e-6, 1e-6], rtol=0.02)
    far = bj.identify(model, meas, CASE1, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST)
    np.testing.assert_allclose(refined.values, far.values, rtol=2e-3)
    assert refined.iterations <= far.iterations
    print(f"linear pass {t_first:.1f} s ({first.iterations} iterations, values "
          f"{first.values}); refinement {refined.iterations} iterations, from the far start "
          f"{far.iterations}")  # fmt: skip
