"""Identification from sensor-like records (issue 18): a record the fit did not make (the time
solve, white sensor noise added to the time signals, a channel that sees none of the unknowns'
lines, lines the model lacks), fitted by the spectral engine under the likelihood."""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj

TRUTH = np.array([0.8e-6, 0.5e-6])
RATE, DUR = 20_000.0, 0.05
# sensor noise per sample: the axial load cell's (1e-3 N a bin) buries every line of these
# radial unknowns (~1e-5 N there); the other two see their strongest lines 32-37 dB over the
# noise (20 log10 of the line over the noise's RMS magnitude sigma sqrt 2)
NOISE = {"x": 4e-9, "Fx[0]": 1.0, "Fz[0]": 0.02}
STATION = "x@-0.06"  # bearing 0's axial station
NOISE[STATION] = 4e-9
CHANNELS = ("x", "Fx[0]", "Fz[0]")  # the records' channels unless told otherwise
UNKNOWNS = [bj.Unknown(0, "inner_radial", 16), bj.Unknown(0, "outer_radial", 14)]
START = TRUTH * [1.5, 0.6]  # 50 % high, 40 % low
FIT = dict(method="spectral", progress=False, final_check=False)


def waviness(inner, outer):
    return (
        bj.Waviness(
            15,
            inner_radial=bj.RaceWaviness.single(16, inner),
            outer_radial=bj.RaceWaviness.single(14, outer),
        ),
        None,
    )


@pytest.fixture(scope="module")
def pair_record():
    """The 15-ball pair at 20000 rpm (2 % modal damping): the time solve's clean signals."""
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    res = bj.simulate(model, waviness(*TRUTH), duration=DUR, transient=0.05, sample_rate=RATE,
                      rtol=1e-9, atol=1e-11)  # fmt: skip
    ch = res.channels()
    clean = {k: np.asarray(ch[k], float) for k in CHANNELS}
    # an accelerometer on the rotor at bearing 0's station (the rotor's axis there)
    clean[STATION] = np.asarray(bj.rotor_signal(res, STATION), float)
    return model, clean


def sensor(clean, seed, scale=1.0, lines=False, f_shaft=20000.0 / 60, channels=CHANNELS):
    rng, phases = np.random.default_rng(seed), np.random.default_rng(seed + 1)
    t = np.arange(int(round(DUR * RATE))) / RATE
    sig = {}
    for k in channels:
        x = clean[k]
        y = x + scale * NOISE[k] * rng.normal(size=x.size)
        if lines:  # 1x, 2x, mains and harmonics, as strong as the strongest waviness line
            top = np.max(np.abs(np.asarray(bj.internal.spectrum_core(x)))[4:])
            for f0, a in ((f_shaft, 1.0), (2 * f_shaft, 0.5), (50.0, 0.5), (150.0, 0.3)):
                y = y + a * top * np.sin(2 * np.pi * f0 * t + phases.uniform(0, 2 * np.pi))
        sig[k] = y
    return bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)


@pytest.mark.slow
def test_a_channel_of_noise_does_not_move_the_fit_and_lines_the_model_lacks_are_left_out(
    pair_record,
):
    model, clean = pair_record
    meas = sensor(clean, 0)
    out = bj.identify(model, meas, UNKNOWNS, waviness(*START), **FIT)
    assert out.misfit == "likelihood" and out.converged
    err = np.abs(out.values - TRUTH)
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    # the axial load cell carried none of the information, and the report says so
    assert out.information["silent"] == ["Fz[0]"]
    for share in out.information["share"].values():
        assert share["Fz[0]"] < 1e-6 and share["Fx[0]"] > 0.5
    assert any("Fz[0]" in n and "none of the information" in n for n in out.notes)

    # 1x, 2x and mains lines as strong as the waviness lines, declared: the same estimate
    lined = sensor(clean, 0, lines=True)
    ex = bj.Exclusions(shaft_orders=(1, 2), mains=50.0, mains_harmonics=4)
    out2 = bj.identify(model, lined, UNKNOWNS, waviness(*START), exclude=ex, **FIT)
    assert np.all(np.abs(out2.values - out.values) < 0.5 * out.standard_errors), out2.table()
    # the floor did not rise under them (they are left out of it)
    for k in CHANNELS:
        assert np.median(out2.noise.sigma[k] / out.noise.sigma[k]) == pytest.approx(1, abs=0.05)


@pytest.mark.slow
def test_error_bars_cover_over_a_hundred_noisy_records(pair_record):
    """100 records, new noise each (the axial channel noise only), scaled so that the unknowns'
    strongest lines stand 10 to 40 dB over it: the 95 % intervals hold the truth in 90-99 % of
    the cases (measured 94 % over the first 50), in the fainter and the stronger half alike,
    from 40-60 % off; where the lines stand under 4x the floor's median (about 11 dB) both
    unknowns are held and flagged instead. A fit costs about 0.2 s warm (the model's
    linearisation is reused)."""
    model, clean = pair_record
    rng = np.random.default_rng(123)
    z, snr, held = [], [], []
    for i in range(100):
        db = rng.uniform(10, 40)
        scale = 10 ** ((37 - db) / 20)  # the base noise: 35-40 dB
        out = bj.identify(model, sensor(clean, 1000 + i, scale), UNKNOWNS, waviness(*START),
                          **FIT)  # fmt: skip
        assert out.converged
        for u, ok, v, se, tv in zip(UNKNOWNS, out.identifiable, out.values,
                                    out.standard_errors, TRUTH):  # fmt: skip
            if not ok:  # lines under the floor: flagged, never a small error
                assert np.isnan(se)
                assert any(u.name in n and "noise floor" in n for n in out.notes), out.notes
                held.append(db)
                continue
            z.append((v - tv) / se)
            best = max(out.information["snr"][u.name].values())
            snr.append(20 * np.log10(best / np.sqrt(2)))  # over the noise's RMS magnitude
    z, snr = np.abs(np.array(z)), np.array(snr)
    assert len(held) <= 20 and all(db < 14 for db in held), held  # only the faintest
    assert snr.min() < 16 and snr.max() > 38  # the range the issue names, as measured
    cover = np.mean(z < 1.96)
    assert 0.90 <= cover <= 0.99, cover
    low = snr < np.median(snr)
    assert np.mean(z[low] < 1.96) >= 0.85 and np.mean(z[~low] < 1.96) >= 0.85  # both halves
    assert np.all(z < 4.5)  # never confidently wrong


@pytest.fixture(scope="module")
def off_speed(pair_record):
    """The pair's model prepared at a speed 0.75 % above the record's (a tachometer's error)."""
    model, clean = pair_record
    return bj.prepare(model.spindle.with_speed_rpm(20150.0), damping=_extra_damping(model))


def _extra_damping(model):
    c = model.numerical_damping
    return np.asarray(model.damping) - np.diag(np.r_[c * np.diag(model.stiffness)[:3], 0, 0])


@pytest.mark.slow
def test_a_speed_off_by_a_tachometer_error_and_unknown_gains_are_fitted(pair_record, off_speed):
    """The model's speed 0.75 % off the record's (the lines 1-2 bins away at 3 kHz): held, the
    fit is confidently wrong (over 10 % off at a few standard errors); with the speed and the
    gains as nuisances (priors 1 % and 10 %), and the 1x, 2x and mains lines declared, the
    amplitudes come within 5 % and 3 standard errors, the speed within 3 of its own (0.004 %),
    the amplitudes' errors hold the gains' (about 7 %: two channels of 10 %), the silent axial
    channel's gain stays at its prior, so does a damping factor the lines (far from the modes)
    do not inform, and the time solve at the fitted speed agrees with the fit's model within
    1 % in the bands."""
    model, clean = pair_record
    meas = sensor(clean, 0)
    held = bj.identify(off_speed, meas, UNKNOWNS, waviness(*START), **FIT)
    err = np.abs(held.values - TRUTH)
    assert np.max(err / TRUTH) > 0.1 and np.max(err / held.standard_errors) > 5, held.table()

    ex = bj.Exclusions(shaft_orders=(1, 2), mains=50.0, mains_harmonics=4)
    nu = bj.Nuisance(speed=0.01, gains=0.1, damping=0.5)
    out = bj.identify(off_speed, sensor(clean, 0, lines=True), UNKNOWNS, waviness(*START),
                      exclude=ex, nuisance=nu, method="spectral", progress=False)  # fmt: skip
    assert out.converged
    err = np.abs(out.values - TRUTH)
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    assert np.all(out.standard_errors / TRUTH > 0.05)  # they hold the gains' uncertainty
    sp = out.nuisance["speed"]
    assert abs(sp["speed_rpm"] - 20000.0) < 3 * sp["standard_error"] * 20150.0, sp
    assert sp["standard_error"] < 1e-4 and sp["scaling_error"] < 1e-2
    assert abs(sp["search"] * 20150.0 - 20000.0) < 20.0  # the search: within a quarter bin
    assert not out.nuisance["gain[Fz[0]]"]["identifiable"]
    for k in ("x", "Fx[0]"):
        g = out.nuisance[f"gain[{k}]"]
        assert g["identifiable"] and abs(g["value"] - 1) < 3 * g["standard_error"]
    assert max(out.check["difference"].values()) < 0.01, out.check["difference"]
    # the lines lie far from the pair's modes: the damping stays at its prior, and says so
    dmp = out.nuisance["damping"]
    assert not dmp["informed"] and dmp["standard_error"] == pytest.approx(0.5, rel=0.05)
    assert sp["informed"] and out.nuisance["gain[x]"]["informed"]
    assert "nuisance speed" in out.table() and "held by its prior" in out.table()


@pytest.mark.slow
def test_error_bars_cover_with_the_speed_off_and_fitted(pair_record, off_speed):
    """50 records, new noise each at 10-40 dB, the model's speed 0.75 % off and fitted (prior
    1 %): the 95 % intervals of the amplitudes and of the speed hold the truth in 90-99 % of the
    cases, from 40-60 % off."""
    model, clean = pair_record
    rng = np.random.default_rng(7)
    z, zs = [], []
    nu = bj.Nuisance(speed=0.01)
    for i in range(50):
        scale = 10 ** ((37 - rng.uniform(10, 40)) / 20)
        out = bj.identify(off_speed, sensor(clean, 2000 + i, scale), UNKNOWNS, waviness(*START),
                          nuisance=nu, **FIT)  # fmt: skip
        assert out.converged
        for ok, v, se, tv in zip(out.identifiable, out.values, out.standard_errors, TRUTH):
            if ok:
                z.append((v - tv) / se)
        sp = out.nuisance["speed"]
        zs.append((sp["value"] - 20000.0 / 20150.0) / sp["standard_error"])
    z, zs = np.abs(np.array(z)), np.abs(np.array(zs))
    assert len(z) >= 80
    assert 0.90 <= np.mean(z < 1.96) <= 0.99, np.sort(z)
    assert 0.88 <= np.mean(zs < 1.96) <= 1.0, np.sort(zs)
    assert np.all(z < 4.5) and np.all(zs < 4.5)


@pytest.mark.slow
def test_an_accelerometer_at_a_bearing_station(pair_record):
    """An accelerometer on the rotor at bearing 0's station (`x@-0.06`: the axis there,
    `x - 0.06 theta_y`) with white noise on the acceleration, integrated twice in the frequency
    domain into the model's displacement (the readers' rule: its noise floor now falls as
    1/f^2), beside the silent axial load cell: the amplitudes within 5 % and 3 standard
    errors, and the axial cell named silent."""
    model, clean = pair_record
    rng = np.random.default_rng(3)
    acc = bj.convert_quantity(clean[STATION], RATE, "displacement", "acceleration")
    acc = acc + 0.05 * np.std(acc) * rng.normal(size=acc.size)
    disp = bj.convert_quantity(acc, RATE, "acceleration", "displacement")
    cell = clean["Fz[0]"] + NOISE["Fz[0]"] * rng.normal(size=acc.size)
    meas = bj.MeasuredSpectrum.from_signals({STATION: disp, "Fz[0]": cell}, RATE, is_complex=False)
    out = bj.identify(model, meas, UNKNOWNS, waviness(*START), **FIT)
    err = np.abs(out.values - TRUTH)
    assert out.misfit == "likelihood" and out.converged
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    assert out.information["silent"] == ["Fz[0]"]
    sig = np.asarray(out.noise.sigma[STATION])
    assert sig[len(sig) // 8] > 10 * sig[len(sig) // 2]  # the integrated floor falls with f


@pytest.mark.slow
def test_a_preload_off_is_fitted_and_the_model_prepared_there(pair_record):
    """The model's preload 20 % over the record's (600 N for 500 N): held, the amplitudes are
    about half the truth at tens of standard errors; with the preload as a nuisance (prior
    30 %) the fit moves the linearisation along its preload derivative, prepares the model at
    the preload found and fits again: the preload within 3 standard errors of 500 N (0.1 %),
    the amplitudes within 5 % and 3 standard errors."""
    model, clean = pair_record
    sp = eqx.tree_at(lambda s: s.preload, model.spindle, jnp.asarray(600.0))
    off = bj.prepare(sp, damping=_extra_damping(model))
    meas = sensor(clean, 0)
    held = bj.identify(off, meas, UNKNOWNS, waviness(*START), **FIT)
    assert np.max(np.abs(held.values - TRUTH) / held.standard_errors) > 10, held.table()
    out = bj.identify(off, meas, UNKNOWNS, waviness(*START), nuisance=bj.Nuisance(preload=0.3),
                      **FIT)  # fmt: skip
    err = np.abs(out.values - TRUTH)
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    pre = out.nuisance["preload"]
    assert pre["informed"] and 2 <= pre["passes"] <= 3
    assert abs(pre["preload_n"] - 500.0) < 3 * pre["standard_error"] * 600.0, pre
    assert pre["standard_error"] < 0.01


@pytest.mark.slow
def test_the_speed_search_leaves_declared_lines_out_and_the_first_order_path_fits_the_speed(
    pair_record, off_speed
):
    """1x, 2x and mains lines ten times the waviness lines: declared, the speed search's scores
    are those of the record without them (their bins count on neither side); undeclared they
    are not. With the first-order path as forward model (`method="linear"`, its bands around
    the Table 3 lines) and the speed as a nuisance, the amplitudes within 5 % and 3 standard
    errors and the speed within 3 of its own, from a model 0.75 % off."""
    from bearingjax._identify.nuisance import search_speed, speed_search

    model, clean = pair_record
    ex = bj.Exclusions(shaft_orders=(1, 2), mains=50.0, mains_harmonics=4)
    rng = np.random.default_rng(5)
    t = np.arange(int(round(DUR * RATE))) / RATE
    quiet, sig = {}, {}
    for k in CHANNELS:
        quiet[k] = x = clean[k] + NOISE[k] * rng.normal(size=t.size)
        top = np.max(np.abs(np.asarray(bj.internal.spectrum_core(clean[k])))[4:])
        for f0 in (20000.0 / 60, 2 * 20000.0 / 60, 50.0, 150.0):
            x = x + 10 * top * np.sin(2 * np.pi * f0 * t + rng.uniform(0, 2 * np.pi))
        sig[k] = x
    plain = bj.MeasuredSpectrum.from_signals(quiet, RATE, is_complex=False)
    loud = bj.MeasuredSpectrum.from_signals(sig, RATE, is_complex=False)
    nu = bj.Nuisance(speed=0.01)
    start = waviness(*START)

    # the bins the search leaves out: the declared lines, widened for their leakage
    mask = bj.estimate_noise(loud, off_speed, start, dataclasses.replace(ex, detect=False),
                             low_bins=4.0).excluded  # fmt: skip
    lin = bj.linearise(off_speed)

    def scores(meas, excluded):
        return search_speed(lin, start, meas, int(DUR * RATE), RATE, 0.02, 0.01, 3, 4.0,
                            excluded)  # fmt: skip

    (f_plain, (_, s_plain)), (f_loud, (_, s_loud)) = scores(plain, mask), scores(loud, mask)
    assert np.max(np.abs(s_loud - s_plain)) < 0.01 * np.max(s_plain), (s_loud, s_plain)
    assert abs(f_loud - f_plain) < 1e-4 and abs(f_loud * 20150.0 - 20000.0) < 20.0
    f_blind, (_, s_blind) = scores(loud, None)
    assert np.max(np.abs(s_blind - s_plain)) > 0.1 * np.max(s_plain)
    # and as identify runs it: the declared lines widened for the record's own leakage
    f_id = speed_search(off_speed, loud, start, nu, "linear", None, 0.02, False, ex)[2]
    assert abs(f_id * 20150.0 - 20000.0) < 20.0

    out = bj.identify(off_speed, loud, UNKNOWNS, start, exclude=ex, nuisance=nu,
                      method="linear", progress=False)  # fmt: skip
    assert out.converged and out.misfit == "likelihood"
    err = np.abs(out.values - TRUTH)
    assert np.all(err < 0.05 * TRUTH) and np.all(err < 3 * out.standard_errors), out.table()
    sp = out.nuisance["speed"]
    assert abs(sp["speed_rpm"] - 20000.0) < 3 * sp["standard_error"] * 20150.0, sp


@pytest.mark.slow
def test_a_model_error_term_keeps_a_noise_free_record_from_confident_errors(pair_record):
    """The time solve's record without sensor noise, fitted by the spectral engine: the floor
    is the record's round-off and leakage, so the noise alone gives errors of 0.04-0.05 %
    with standard errors of 1e-6 (measured: 660 and 614 standard errors off, confidently
    wrong). With `model_error=0.01` (the engine's lines right to 1 %) the same estimate gets
    standard errors of 0.36 % (0.15-0.18 of them off)."""
    model, clean = pair_record
    meas = bj.MeasuredSpectrum.from_signals({k: clean[k] for k in CHANNELS}, RATE,
                                            is_complex=False)  # fmt: skip
    bare = bj.identify(model, meas, UNKNOWNS, waviness(*START), **FIT)
    assert np.all(np.abs(bare.values - TRUTH) > 50 * bare.standard_errors), bare.table()
    out = bj.identify(model, meas, UNKNOWNS, waviness(*START), model_error=0.01, **FIT)
    err = np.abs(out.values - TRUTH)
    assert np.all(err < 0.005 * TRUTH) and np.all(err < 1.0 * out.standard_errors), out.table()
    assert np.all((out.standard_errors > 1e-3 * TRUTH) & (out.standard_errors < 1e-2 * TRUTH))
    with pytest.raises(ValueError, match=r"model_error must lie in \[0, 1\)"):
        bj.identify(model, meas, UNKNOWNS, waviness(*START), model_error=-0.1, **FIT)


def test_the_posterior_refuses_what_it_cannot_sample():
    from types import SimpleNamespace

    with pytest.raises(ValueError, match="draws must be an integer >= 10"):
        bj.sample_posterior(SimpleNamespace(problem=None), draws=5)
    with pytest.raises(ValueError, match="result: holds no fit"):
        bj.sample_posterior(SimpleNamespace(problem=None, theta=None))
    pb = SimpleNamespace(method="time")
    with pytest.raises(ValueError, match="misfit 'log' is not a likelihood"):
        bj.sample_posterior(SimpleNamespace(problem=pb, theta=np.zeros(2), misfit="log"))
    with pytest.raises(ValueError, match="method 'time'; NUTS evaluates"):
        bj.sample_posterior(SimpleNamespace(problem=pb, theta=np.zeros(2), misfit="likelihood"))
    spectral = SimpleNamespace(problem=SimpleNamespace(method="spectral"), theta=np.zeros(2),
                               misfit="likelihood", covariance=None)  # fmt: skip
    with pytest.raises(ValueError, match="none of the fitted unknowns is identifiable"):
        bj.sample_posterior(spectral)


NUTS = dict(draws=300, warmup=200, chains=2, progress=False)


@pytest.mark.slow
def test_the_nuts_posterior_beside_gauss_newton_and_its_intervals_cover(pair_record):
    """NUTS (BlackJAX) on the fit's likelihood through the spectral engine: on one record its
    intervals match the Gauss-Newton ones (a near-Gaussian case, chains mixed); the composite
    likelihood over Hann-correlated bins alone is 20-35 % narrow, which the curvature
    adjustment corrects; over 50 records of 10-40 dB the adjusted 95 % intervals cover in
    90-99 % of the cases, the unadjusted ones less (measured over 150 records, 276 intervals
    of the records not held under the floor: adjusted 0.942, unadjusted 0.819, Gauss-Newton
    0.949; these are its first 50). About 1.4 s a record warm (2 chains x 500 transitions;
    `experiments/identify_posterior.py`)."""
    model, clean = pair_record
    out = bj.identify(model, sensor(clean, 0), UNKNOWNS, waviness(*START), **FIT)
    post = bj.sample_posterior(out, **NUTS)  # the programs the 50 records below reuse
    assert post.converged and post.divergences == 0, post.table()
    assert np.all(post.rhat < 1.02) and np.all(post.ess > 150)
    np.testing.assert_allclose(post.fit_values, out.values, rtol=1e-12)
    iv, gn = post.interval(), post.fit_interval()
    width = gn[:, 1] - gn[:, 0]
    assert np.all(np.abs(iv - gn) < 0.1 * width[:, None]), post.table()
    np.testing.assert_allclose(post.std(), out.standard_errors, rtol=0.1)
    narrow = np.std(post.raw.reshape(-1, 2), axis=0) / (out.standard_errors / out.values)
    assert np.all((narrow > 0.6) & (narrow < 0.85)), narrow
    assert "posterior 95%" in post.table() and len(post.plot().axes) == 2

    rng = np.random.default_rng(11)
    z_adj, z_raw = [], []
    for i in range(50):
        scale = 10 ** ((37 - rng.uniform(10, 40)) / 20)
        fit = bj.identify(model, sensor(clean, 9000 + i, scale), UNKNOWNS, waviness(*START),
                          **FIT)  # fmt: skip
        if not fit.identifiable.all():  # both held under the floor (the test above)
            continue
        p = bj.sample_posterior(fit, seed=i, **NUTS)
        lo, hi = p.interval().T
        z_adj += list((lo <= TRUTH) & (TRUTH <= hi))
        q = np.exp(np.quantile(p.raw.reshape(-1, 2), [0.025, 0.975], axis=0))
        z_raw += list((q[0] <= TRUTH) & (TRUTH <= q[1]))
    assert len(z_adj) >= 80
    cover, raw = np.mean(z_adj), np.mean(z_raw)
    assert 0.90 <= cover <= 0.99 and raw < cover - 0.03, (cover, raw)
