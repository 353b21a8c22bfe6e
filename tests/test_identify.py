"""Identification of waviness from spectra: small twin experiments."""

import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj

DUR, TR, RATE = 0.016, 0.004, 6000.0
FAST = dict(rtol=1e-6, atol=1e-8, progress=False)


@pytest.fixture(scope="module")
def setup(paper_spindle):
    model = bj.prepare(paper_spindle)
    truth = bj.presets.jang_jeong_2004_case(1)
    res = bj.simulate(model, truth, duration=DUR, transient=TR, sample_rate=RATE)
    ch = res.channels()
    sig = {k: np.asarray(ch[k]) for k in ("Fz[0]", "Fz[1]")}
    return model, truth, sig


def _wrap(angle):
    return np.angle(np.exp(1j * np.asarray(angle)))


def _noisy(meas, noise, seed):
    rng = np.random.default_rng(seed)
    ch = {k: v * (1 + noise * rng.normal(size=v.shape)) for k, v in meas.channels.items()}
    return bj.MeasuredSpectrum(meas.frequencies, ch, meas.is_complex)


def test_twin_case1_amplitudes_from_magnitude_spectra(setup):
    model, truth, sig = setup
    meas = _noisy(bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False), 0.01, 0)
    unk = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]
    out = bj.identify(model, meas, unk, truth, initial=[1.5e-6, 0.5e-6], transient=TR, **FAST)
    np.testing.assert_allclose(out.values, [1e-6, 1e-6], rtol=0.02)
    assert out.converged and np.all(out.identifiable)
    assert np.all(np.isfinite(out.standard_errors)) and np.all(out.standard_errors > 0)
    assert out.loss_history[-1] < 1e-2 * out.loss_history[0]
    assert out.lines and all(0 < f < meas.frequencies[-1] for f, _ in out.lines)

    # Standard errors follow the noise: the same noise pattern 4x stronger gives 4x the
    # standard errors (same structure, so the compiled programs are reused).
    out4 = bj.identify(model, _noisy(bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False),
                                     0.04, 0), unk, truth, initial=[1.5e-6, 0.5e-6],
                       transient=TR, **FAST)
    np.testing.assert_allclose(out4.values, [1e-6, 1e-6], rtol=0.08)
    np.testing.assert_allclose(out4.standard_errors / out.standard_errors, 4.0, rtol=0.15)


def test_relative_phase_from_complex_spectrum(setup):
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(0, "balls", 2, "phase"), bj.Unknown(1, "inner_radial", 16, "phase")]
    true = np.array([np.mean(np.asarray(truth[0].balls.phases)[:, 0]), 0.0])
    out = bj.identify(model, meas, unk, truth, initial=true + [0.4, -0.5], transient=TR, **FAST)
    rel = np.angle(np.exp(1j * ((out.values[1] - out.values[0]) - (true[1] - true[0]))))
    assert abs(np.degrees(rel)) < 5.0
    assert np.all(out.identifiable) and np.all(out.standard_errors < np.radians(5))


def test_optax_lbfgs_and_adam(setup):
    # The same structure as the relative-phase test: its Jacobian program is reused.
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(0, "balls", 2, "phase"), bj.Unknown(1, "inner_radial", 16, "phase")]
    true = np.array([np.mean(np.asarray(truth[0].balls.phases)[:, 0]), 0.0])
    lb = bj.identify(model, meas, unk, truth, initial=true + [0.3, -0.4], transient=TR,
                     optimiser="lbfgs", **FAST)
    assert lb.converged
    np.testing.assert_allclose(np.degrees(_wrap(lb.values - true)), 0.0, atol=2.0)
    ad = bj.identify(model, meas, unk, truth, initial=true + [0.3, -0.4], transient=TR,
                     optimiser="adam", steps=40, learning_rate=0.1, **FAST)
    np.testing.assert_allclose(np.degrees(_wrap(ad.values - true)), 0.0, atol=5.0)
    assert ad.loss_history[-1] < 0.05 * ad.loss_history[0]


def test_phase_not_identifiable_from_magnitude(setup):
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    unk = [bj.Unknown(1, "inner_radial", 16, "phase")]
    out = bj.identify(model, meas, unk, truth, initial=[0.6], transient=TR, **FAST)
    assert not out.identifiable[0] and np.isnan(out.standard_errors[0])
    assert out.values[0] == pytest.approx(0.6)  # held, not fitted
    assert any("magnitude spectrum" in n for n in out.notes)
    assert out.fitted.channels.keys() == meas.channels.keys()


def test_shared_lines_decide_phase_observability(paper_spindle):
    from bearingjax._identify import _active_components, _shares_lines

    model = bj.prepare(paper_spindle)
    f = np.arange(2049) * 5.0
    case1 = bj.presets.jang_jeong_2004_case(1)
    alone = bj.Unknown(1, "inner_radial", 16, "phase")
    assert not _shares_lines(model, case1, alone, _active_components(case1), f, 10.0)
    # one ball's phase: the other balls' waviness of the same order makes the same lines
    one_ball = bj.Unknown(0, "balls", 2, "phase", ball=3)
    assert _shares_lines(model, case1, one_ball, _active_components(case1), f, 10.0)
    # radial and axial waviness of the same order on the same race share their lines
    both = (case1[0], bj.Waviness(16, inner_radial=bj.RaceWaviness.single(16, 1e-6),
                                  inner_axial=bj.RaceWaviness.single(16, 0.5e-6)))
    assert _shares_lines(model, both, alone, _active_components(both), f, 10.0)


def test_identify_input_errors(setup):
    model, truth, sig = setup
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    unk = [bj.Unknown(0, "balls", 2)]
    with pytest.raises(ValueError, match="not model channels"):
        bj.identify(model, bj.MeasuredSpectrum(meas.frequencies, {"Fq[7]": meas.channels["Fz[0]"]},
                                               False), unk, truth, **FAST)
    with pytest.raises(ValueError, match="initial: 1 values"):
        bj.identify(model, meas, unk, truth, initial=[1e-6, 2e-6], **FAST)
    with pytest.raises(ValueError, match="bearing must be in 0..1"):
        bj.identify(model, meas, [bj.Unknown(2, "balls", 2)], truth, **FAST)
    with pytest.raises(ValueError, match="optimiser must be"):
        bj.identify(model, meas, unk, truth, optimiser="newton", **FAST)
    with pytest.raises(ValueError, match="order 3 is not in the template"):
        bj.identify(model, meas, [bj.Unknown(0, "balls", 3)], truth, **FAST)
    with pytest.raises(ValueError, match="component must be one of"):
        bj.Unknown(0, "cage", 2)


def test_measured_spectrum_validation_and_files(tmp_path):
    f = np.arange(16) * 10.0
    with pytest.raises(ValueError, match="uniform grid"):
        bj.MeasuredSpectrum(f ** 1.01, {"x": np.ones(16)}, False)
    with pytest.raises(ValueError, match="NaN"):
        bj.MeasuredSpectrum(f, {"x": np.full(16, np.nan)}, False)
    with pytest.raises(ValueError, match="shape"):
        bj.MeasuredSpectrum(f, {"x": np.ones(5)}, False)
    m = bj.MeasuredSpectrum(f, {"Fz[0]": np.arange(16.0) + 1j}, True, {"Fz[0]": "N"})
    m.save_npz(tmp_path / "m.npz")
    back = bj.MeasuredSpectrum.load_npz(tmp_path / "m.npz", channels=["Fz[0]"], units={"Fz[0]": "N"})
    np.testing.assert_allclose(back.channels["Fz[0]"], m.channels["Fz[0]"])
    with pytest.raises(ValueError, match="missing channels"):
        bj.MeasuredSpectrum.load_npz(tmp_path / "m.npz", channels=["x"])
    with pytest.raises(ValueError, match="expected 'kN'"):
        bj.MeasuredSpectrum.load_npz(tmp_path / "m.npz", units={"Fz[0]": "kN"})
    csv = tmp_path / "m.csv"
    csv.write_text("frequency_hz,x,x_imag\n" + "\n".join(f"{v},{i},{-i}" for i, v in enumerate(f)))
    c = bj.MeasuredSpectrum.load_csv(csv)
    assert c.is_complex and c.channels["x"][3] == 3 - 3j
    m.save_csv(tmp_path / "round.csv")
    back = bj.MeasuredSpectrum.load_csv(tmp_path / "round.csv")
    assert back.is_complex and np.array_equal(back.channels["Fz[0]"], m.channels["Fz[0]"])
    np.testing.assert_array_equal(back.frequencies, m.frequencies)
    m.magnitude().save_csv(tmp_path / "mag.csv")
    assert not bj.MeasuredSpectrum.load_csv(tmp_path / "mag.csv").is_complex
    with pytest.raises(ValueError, match="first column"):
        (tmp_path / "bad.csv").write_text("f,x\n0,1\n")
        bj.MeasuredSpectrum.load_csv(tmp_path / "bad.csv")


def test_misfit_forms(setup):
    """The band residuals of each misfit form, on synthetic spectra (no simulation)."""
    from bearingjax._identify import _make_problem, _residual_parts

    model, truth, sig = setup
    unk = [bj.Unknown(0, "balls", 2)]
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    for form in ("log", "linear", "complex"):
        m = meas if form == "complex" else meas.magnitude()
        pb = _make_problem(model, m, truth, unk, unk, TR, 2.0, 1e-3, 1e-6, 1e-8,
                           "log" if form == "complex" else form)
        data = [np.asarray(m.channels[k]) for k in pb.names]
        model_sp = tuple(jnp.asarray(1.1 * d) for d in data)  # 10 % too strong everywhere
        band, broad = (np.asarray(a) for a in _residual_parts(model_sp, pb))
        idx = np.asarray(pb.band)
        rel = np.concatenate([np.abs(d[idx]) / float(sc) for d, sc in zip(data, pb.scale)])
        if form == "log":
            strong = rel > 0.1  # far above the -60 dB floor
            np.testing.assert_allclose(band[strong], np.log(1.1), rtol=2e-2)
            assert np.all(band >= 0) and np.all(band <= np.log(1.1) + 1e-12)
        elif form == "linear":
            np.testing.assert_allclose(band, 0.1 * rel, rtol=1e-12)
        else:
            re_im = np.concatenate([np.concatenate([np.real(d[idx]), np.imag(d[idx])]) / float(sc)
                                    for d, sc in zip(data, pb.scale)])
            np.testing.assert_allclose(band, 0.1 * re_im, rtol=1e-10, atol=1e-14)
        assert band.size == pb.band_size
        full = np.concatenate([np.abs(d) / float(s) for d, s in zip(data, pb.broad_scale)])
        np.testing.assert_allclose(broad, 0.1 * full, rtol=1e-12)
    with pytest.raises(ValueError, match="amplitude must be"):
        bj.identify(model, meas.magnitude(), unk, truth, amplitude="dB", **FAST)


def test_inseparable_parameters_are_named():
    from bearingjax._identify import _inseparable

    rng = np.random.default_rng(0)
    a, b, c = rng.normal(size=(3, 50))
    # columns 0 and 2 act on the data in the same way (2x apart): only their sum is identified
    jac = np.stack([a, b, 2.0 * a, c], axis=1)
    assert list(_inseparable(jac.T @ jac)) == [0, 2]
    assert _inseparable(np.stack([a, b, c], axis=1).T @ np.stack([a, b, c], axis=1)).size == 0
