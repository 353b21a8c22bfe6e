"""Identification of waviness from spectra: small twin experiments."""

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


def test_twin_case1_amplitudes_from_magnitude_spectra(setup):
    model, truth, sig = setup
    rng = np.random.default_rng(0)
    meas = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    noisy = {k: v * (1 + 0.01 * rng.normal(size=v.shape)) for k, v in meas.channels.items()}
    meas = bj.MeasuredSpectrum(meas.frequencies, noisy, False)
    unk = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]
    out = bj.identify(model, meas, unk, truth, initial=[1.5e-6, 0.5e-6], transient=TR, steps=10,
                      **FAST)
    np.testing.assert_allclose(out.values, [1e-6, 1e-6], rtol=0.02)
    assert np.all(out.identifiable)
    assert np.all(np.isfinite(out.standard_errors)) and np.all(out.standard_errors > 0)
    assert out.loss_history[-1] < 1e-2 * out.loss_history[0]


def test_phase_from_complex_spectrum(setup):
    model, truth, sig = setup
    true_phase = 0.0  # the template's phase of the right bearing's inner race l=16
    meas_c = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(1, "inner_radial", 16, "phase")]
    out = bj.identify(model, meas_c, unk, truth, initial=[0.6], transient=TR, steps=6, **FAST)
    assert abs(np.degrees(out.values[0] - true_phase)) < 5.0
    assert out.identifiable[0]


@pytest.mark.xfail(reason="known gap (issue 4 open): in a 16 ms record with a start-up transient "
                   "and 67 Hz bins the magnitude spectrum still depends on the absolute phase by "
                   "more than the 1 % threshold, so it is not flagged", strict=False)
def test_phase_not_identifiable_from_magnitude(setup):
    model, truth, sig = setup
    meas_c = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=True)
    unk = [bj.Unknown(1, "inner_radial", 16, "phase")]
    out_m = bj.identify(model, meas_c.magnitude(), unk, truth, initial=[0.6], transient=TR,
                        steps=1, **FAST)
    assert not out_m.identifiable[0]
    assert np.isnan(out_m.standard_errors[0])
    assert any("magnitude spectrum" in n for n in out_m.notes)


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
    with pytest.raises(ValueError, match="first column"):
        (tmp_path / "bad.csv").write_text("f,x\n0,1\n")
        bj.MeasuredSpectrum.load_csv(tmp_path / "bad.csv")
