"""Peak finding (true amplitudes, thresholds, ordering), line precedence, labelling with the
frequency families of Tables 3-5 (on a stand-in model: no simulation), the peak table."""

from types import SimpleNamespace

import numpy as np
import pytest

import bearingjax as bj
from bearingjax._frequencies import LineSet

N, DT = 4096, 1e-4  # 0.4096 s at 10 kHz: bins of 2.44 Hz
T = np.arange(N) * DT
DF = 1 / (N * DT)
Z = 16


def lines_signal(*lines):
    """Sum of ``(amplitude, frequency_hz)`` cosines."""
    return sum(a * np.cos(2 * np.pi * f * T + 0.3 * k) for k, (a, f) in enumerate(lines))


def test_two_lines_strongest_first_with_thresholds():
    f1, f2, f3 = 200.3 * DF, 350.71 * DF, 500.5 * DF
    spec = bj.amplitude_spectrum(lines_signal((1.0, f1), (0.01, f2), (1e-5, f3)), DT)
    p = bj.find_peaks(spec, threshold_db=-60.0)
    assert [round(x.frequency / DF, 2) for x in p] == [200.3, 350.71]
    assert abs(p[0].amplitude - 1.0) < 1e-5 and abs(p[1].amplitude - 0.01) < 1e-5
    assert p[0].level_db == pytest.approx(0.0, abs=1e-9)
    assert p[1].level_db == pytest.approx(-40.0, abs=1e-3)
    assert [x.level_db for x in bj.find_peaks(spec, -110.0, fmin=10.0)] == pytest.approx(
        [0.0, -40.0, -100.0], abs=1e-2
    )
    assert len(bj.find_peaks(spec, threshold_db=-30.0)) == 1
    assert len(bj.find_peaks(spec, -110.0, fmin=10.0, max_peaks=2)) == 2
    # A frequency range: the weak line alone, now the reference.
    (q,) = bj.find_peaks(spec, fmin=300 * DF, fmax=400 * DF)
    assert q.frequency == pytest.approx(f2, abs=1e-3 * DF) and q.level_db == pytest.approx(0.0)
    assert bj.find_peaks(spec, fmin=6000.0) == []


def test_nearest_line_precedence():
    def ln(f, label, source="bearing 0: inner l=16", harmonic=1, sideband=0):
        return bj.SpectralLine(f, label, "axial", source, harmonic, sideband)

    principal, harmonic2, harmonic3 = (
        ln(100.0, "I"),
        ln(100.0, "I*2", harmonic=2),
        ln(100.0, "I*3", harmonic=3),
    )
    sideband = ln(100.0, "(1,1)", harmonic=1, sideband=1)
    tol = 1.0
    assert LineSet([sideband, harmonic3, principal, harmonic2]).nearest(100.0, tol) is principal
    assert LineSet([sideband, harmonic3, harmonic2]).nearest(100.0, tol) is harmonic2
    assert LineSet([sideband, harmonic3]).nearest(100.0, tol) is harmonic3
    # Nearer wins over rank; nothing beyond the tolerance.
    near_sb = ln(100.1, "(1,2)", sideband=2)
    assert LineSet([ln(100.5, "I"), near_sb]).nearest(100.0, tol) is near_sb
    assert LineSet([ln(101.2, "I")]).nearest(100.0, tol) is None
    # Forcing lines win over a natural frequency unless the natural one is over tol/2 nearer.
    mode = bj.SpectralLine(200.0, "n:x", "radial", "rotor")
    assert LineSet([mode, ln(200.4, "O")]).nearest(200.0, tol).label == "O"
    assert LineSet([mode, ln(200.6, "O")]).nearest(200.0, tol) is mode
    assert LineSet([mode]).nearest(200.3, tol) is mode
    assert LineSet([mode]).nearest(200.6, tol) is None


def fake_model(speed_rpm=10000.0):
    """What line_contexts reads from a RotorModel: two 16-ball bearings, inner ring rotating."""
    w = speed_rpm * 2 * np.pi / 60
    bearing = SimpleNamespace(n_balls=Z)
    state = SimpleNamespace(cage_speed=0.4 * w, spin_speed=2.3 * w)
    return SimpleNamespace(
        spindle=SimpleNamespace(speed=w, bearings=[bearing, bearing], rotating="inner"),
        bearings=[state, state],
    )


def test_candidate_lines_and_labelled_peaks():
    model = fake_model()
    (ctx, _) = bj.line_contexts(model)
    f, fc, fb = ctx.shaft_frequency, ctx.cage_frequency, ctx.ball_spin_frequency
    assert (f, fc, fb) == pytest.approx((10000 / 60, 0.4 * 10000 / 60, 2.3 * 10000 / 60))
    wav = [
        bj.Waviness(Z, balls=bj.BallWaviness.uniform(Z, 2, 1e-6)),
        bj.Waviness(Z, inner_radial=bj.RaceWaviness.single(Z, 1e-6)),
    ]
    mode = SimpleNamespace(frequency=1234.0, name="rocking", kind="radial")
    lines = bj.candidate_lines(model, wav, natural_frequencies=[mode])
    got = {(ln.label, round(ln.frequency, 6)) for ln in lines.lines}
    fi = Z * (f - fc)
    for want in [
        ("B", 2 * fb),
        ("B", 2 * fb - fc),
        ("C", fc),
        ("I", fi),
        ("f", f),
        ("n:rocking", 1234.0),
        ("I*2", 2 * fi),
    ]:
        assert (want[0], round(want[1], 6)) in got, want
    assert any(ln.sideband > 0 and ln.source.startswith("bearings 0,1") for ln in lines.lines)

    # Lines at predicted frequencies (between bins) and one that nothing predicts.
    x = lines_signal((1.0, fi), (0.3, 2 * fb - fc), (0.1, 1234.0 + 0.2 * DF), (0.05, 3111.1))
    spec = bj.amplitude_spectrum(x, DT, name="Fz", unit="N")
    peaks = bj.labelled_peaks(spec, model, wav, threshold_db=-40.0, natural_frequencies=[mode])
    assert [p.label for p in peaks] == ["I", "B", "n:rocking", "unexplained"]
    assert [p.amplitude for p in peaks] == pytest.approx([1.0, 0.3, 0.1, 0.05], rel=1e-4)
    assert peaks[0].frequency == pytest.approx(fi, abs=0.01 * DF)

    # Tolerance: the true frequency matches within 0.1 bin, the bin's own frequency does not.
    assert abs(peaks[1].bin_frequency - (2 * fb - fc)) > 0.1 * DF
    near = bj.label_peaks(peaks, lines, 0.1 * DF)
    assert near[1].label == "B" and near[1].bin_amplitude == peaks[1].bin_amplitude
    d = min(abs(ln.frequency - peaks[3].frequency) for ln in lines.lines)
    assert bj.label_peaks(peaks, lines, 0.99 * d)[3].label == "unexplained"
    assert bj.label_peaks(peaks, lines, 1.01 * d)[3].label != "unexplained"

    table = bj.peak_table(peaks)
    assert table[0]["label"] == "I" and table[0]["direction"] == "axial"
    assert table[0]["frequency_hz"] == peaks[0].frequency
    assert table[0]["amplitude"] == pytest.approx(1.0, rel=1e-4)
    assert table[0]["bin_amplitude"] < table[0]["amplitude"]  # scalloping, corrected
    assert table[3]["label"] == "unexplained" and table[3]["source"] == ""


def test_plot_spectrum_annotates_the_peaks():
    import matplotlib

    matplotlib.use("Agg")
    spec = bj.amplitude_spectrum(lines_signal((1.0, 500.3), (0.1, 1500.7)), DT, name="x")
    peaks = bj.find_peaks(spec, threshold_db=-40.0)
    ax = bj.plot_spectrum(spec, peaks, fmax=2000.0)
    texts = [a for a in ax.texts]
    assert [t.get_text() for t in texts] == ["unexplained", "unexplained"]
    assert [t.xy for t in texts] == [(p.frequency, p.amplitude) for p in peaks]
    assert ax.get_title() == "x"
