"""The steady-state spectral engine (bearingjax._spectral): its second-order lines are the time
solve's (sum, difference and harmonic lines of Tables 3-5 that the first-order path lacks), they
scale as products of two amplitudes, its derivatives match central differences, its own check
flags where the series fails, and the Monte Carlo by it reproduces the time solve's band levels.

Sizes: the paper's spindle (Z = 16) with 2 % modal damping and the paper's case 1 at 0.1 um
(one engine compile, one 0.03 s time solve started on the engine's steady state); the Monte
Carlo against the time solve (a 15-ball pair at 20000 rpm, 0.1 s records) is marked slow.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel
from test_linear import fit_lines

import bearingjax as bj
from bearingjax._montecarlo.summary import study_setup
from bearingjax._results import RESULTS, SolverError

AMP = 0.1e-6


@pytest.fixture(scope="module")
def model(paper_spindle):
    return bj.prepare(paper_spindle, damping=bj.modal_damping(paper_spindle, 0.02))


@pytest.fixture(scope="module")
def sm(model):
    return bj.spectral_model(model)


def case1(amp=AMP, inner_phase=0.0):
    left, right = bj.presets.jang_jeong_2004_case(1, amplitude=amp)
    inner = bj.RaceWaviness((16,), jnp.asarray([amp]), jnp.asarray([inner_phase]))
    return left, bj.Waviness(16, inner_radial=inner)


@pytest.fixture(scope="module")
def res(sm):
    return bj.spectral_response(sm, case1())


def second_order(table):
    return [ln for ln in table if ln.order == 2]


def test_engine_knows_its_terms(sm, res):
    # The balls are alike: the Hessians have exactly the azimuth harmonics of the derivation.
    assert float(sm.terms.variation) < 1e-10
    assert res.result == RESULTS.successful and res.method == "spectral"
    # At 0.1 um the next order is about 1 % of the last one kept (measured 0.0095).
    assert 1e-3 < float(res.residual) < 3e-2
    assert float(res.min_contact_load) > 0
    # First-order lines are linear_response's, exactly.
    lin = bj.linear_response(sm.lin, case1())
    n1 = lin.frequencies.shape[0]
    np.testing.assert_allclose(np.asarray(res.q[:n1]), np.asarray(lin.q), rtol=1e-12, atol=1e-22)


def test_line_table_remainder_bounds_what_it_leaves_out(res):
    """`remainder(channel, threshold)` counts once the lines `line_table(channel, threshold)`
    leaves out: the table and the remainder hold every moving line, their powers add up to the
    channel's, and the signal of the lines left out never exceeds their `amplitude_sum`."""
    for ch in ("z", "Fx[1]"):
        full, table = res.line_table(ch, -1.0), res.line_table(ch, 1e-3)
        rest = res.remainder(ch, 1e-3)
        ref = abs(full[0].amplitude)
        assert rest.count == len(full) - len(table) > 10 and abs(rest.reference - ref) < 1e-14 * ref
        power = lambda lines: 0.5 * sum(abs(ln.amplitude) ** 2 for ln in lines)  # noqa: E731
        assert abs(power(table) + rest.rms**2 - power(full)) < 1e-12 * power(full)
        out = [ln for ln in full if abs(ln.amplitude) <= 1e-3 * ref]
        ts = np.linspace(0.0, 0.5, 20001)
        sig = sum(np.real(ln.amplitude * np.exp(2j * np.pi * ln.frequency * ts)) for ln in out)
        assert np.max(np.abs(sig)) <= rest.amplitude_sum
        assert rest.largest <= 1e-3 * ref and rest.relative <= 1e-3 * rest.count
        print(ch, rest)
    with pytest.raises(ValueError, match="threshold"):
        res.remainder("z", -1.0)


def worst_line_errors(res, sim, channels, level=1e-3):
    """Worst relative error of the engine's first- and second-order lines above `level` of
    their channel's strongest, against a least-squares fit of the time solve at every line the
    engine has above 1e-6 (lines left out of a fit leak into those fitted)."""
    chans = sim.channels()
    worst, labels = {1: 0.0, 2: 0.0}, set()
    for name in channels:
        table = [ln for ln in res.line_table(name, 1e-6) if ln.frequency < 10_000]
        freqs = np.asarray(sorted({round(ln.frequency, 6) for ln in table}))
        fitted = fit_lines(sim.ts, chans[name], freqs)
        peak = abs(table[0].amplitude)
        for ln in table:
            if abs(ln.amplitude) < level * peak:
                continue
            got = fitted[np.argmin(np.abs(freqs - ln.frequency))]
            o = ln.order
            worst[o] = max(worst[o], abs(got - ln.amplitude) / abs(ln.amplitude))
            if o == 2:
                labels.add(ln.label)
    return worst, labels


def test_second_order_lines_are_the_time_solves(model, sm, res):
    """Every line above 1e-3 of its channel's strongest, first and second order, against the
    time solve started on the engine's steady state (no transient): within 1e-3; above 1e-4
    within 1e-2 (a 0.03 s record: the weakest lines are near the fit's floor)."""
    # y0="steady": simulate asks the engine for its state at t = 0 (res.state_at(0.0)).
    sim = bj.simulate(
        model, case1(), duration=0.03, transient=0.0, sample_rate=20_000.0, y0="steady"
    )
    chans = ("x", "z", "Fx[1]", "Fz[0]")
    worst, _ = worst_line_errors(res, sim, chans, 1e-3)
    assert worst[1] < 1e-3 and worst[2] < 1e-3, worst
    worst, labels = worst_line_errors(res, sim, chans, 1e-4)
    assert worst[1] < 1e-2 and worst[2] < 1e-2, worst
    # Tables 4-5 and 3 (*2): 4 f_b (ball l=2 harmonic), f_c -+ 4 f_b, inner x ball sidebands,
    # the inner line's harmonic 32 (f_i - f_c), the cage line of the balls' unequal sizes.
    for want in ("4f_b", "f_c-4f_b", "f_c+4f_b", "32f_i-32f_c", "f_c", "16f_i-16f_c+2f_b"):
        assert want in labels, (want, labels)


@pytest.mark.slow
@pytest.mark.parametrize("rpm", [1000.0, 30000.0])
def test_lines_hold_from_low_to_high_speed(rpm):
    """Case 1 at 0.1 um on the paper's spindle at 1000 and 30000 rpm (measured: first-order
    lines within 1e-5, second-order within 5e-5 of the time solve)."""
    sp = bj.presets.jang_jeong_2004(speed_rpm=rpm)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    sm = bj.spectral_model(model)
    res = bj.spectral_response(sm, case1())
    fc = float(bj.line_contexts(model)[0].cage_frequency)
    sim = bj.simulate(model, case1(), duration=max(0.03, 3.0 / fc), transient=0.0, y0="steady")
    worst, _ = worst_line_errors(res, sim, ("x", "z", "Fx[1]", "Fz[0]"))
    assert worst[1] < 1e-3 and worst[2] < 1e-3, worst


@pytest.mark.slow
def test_case_2_lines_are_the_time_solves(model, sm):
    """The paper's case 2 (inner race order 15 on the left bearing, outer race order 16 on the
    right) at 0.1 um: its first- and second-order lines within 1e-3 of the time solve above 1e-3
    of their channel's strongest (the two races' sum line across the bearings, through the
    rotor), within 1e-2 above 1e-4 (the outer race's harmonic 32 f_c, the difference line).
    Labels read `f_o` (0 here: the outer ring stands) where the outer race's lines sit."""
    waviness = bj.presets.jang_jeong_2004_case(2, amplitude=AMP)
    res = bj.spectral_response(sm, waviness)
    assert float(res.residual) < 3e-2
    sim = bj.simulate(
        model, waviness, duration=0.03, transient=0.0, sample_rate=20_000.0, y0="steady"
    )
    chans = ("x", "z", "Fx[1]", "Fz[0]")
    worst, labels = worst_line_errors(res, sim, chans, 1e-3)
    assert worst[1] < 1e-3 and worst[2] < 1e-3, worst
    assert "15f_i-16f_o" in labels, labels  # inner (left) x outer (right), through the rotor
    worst, labels = worst_line_errors(res, sim, chans, 1e-4)
    assert worst[1] < 1e-2 and worst[2] < 1e-2, worst
    # The outer race's harmonic and the difference line of the two races (above 1e-4).
    for want in ("32f_o-32f_c", "15f_i+16f_o-32f_c"):
        assert want in labels, (want, labels)


def test_second_order_lines_scale_as_products(sm, res):
    """Homogeneity: doubling the ball waviness doubles its first-order lines, quadruples its
    own harmonic (ball x ball) and doubles the ball x inner sidebands."""
    left, right = case1()
    balls = left.balls
    big = bj.Waviness(16, balls=bj.BallWaviness(balls.orders, 2 * balls.amplitudes, balls.phases))
    res2 = bj.spectral_response(sm, (big, right))
    ctx = bj.line_contexts(sm.model)[0]
    fb, fc = float(ctx.ball_spin_frequency), float(ctx.cage_frequency)
    f, fi = float(ctx.shaft_frequency), float(ctx.inner_race_frequency)
    cases = (("z", 2 * fb, 2.0), ("z", 4 * fb, 4.0), ("x", fc + 4 * fb, 4.0))
    cases += (("z", 16 * (fi - fc) + 2 * fb, 2.0),)
    del f
    for ch, freq, ratio in cases:
        a1, a2 = res.amplitude_at(ch, freq, 1e-6), res2.amplitude_at(ch, freq, 1e-6)
        assert float(a1) > 0, (ch, freq)
        assert_rel(float(a2 / a1), ratio, 1e-9, f"{ch} at {freq:.3f} Hz")


def test_second_order_gradient_matches_central_difference(sm):
    """d(line)/d(inner amplitude, inner phase, damping scale) of a second-order sideband, by AD
    through the implicit Hessians and H(omega), against central differences."""
    ctx = bj.line_contexts(sm.model)[0]
    freq = 16 * float(ctx.inner_race_frequency - ctx.cage_frequency) + 2 * float(
        ctx.ball_spin_frequency
    )

    def line(p):
        left, _ = case1()
        inner = bj.RaceWaviness((16,), jnp.asarray([p[0]]), jnp.asarray([p[1]]))
        m = eqx.tree_at(lambda s: s.lin.damping, sm, sm.lin.damping * p[2])
        r = bj.spectral_response(m, (left, bj.Waviness(16, inner_radial=inner)), check=False)
        return jnp.real(r.complex_amplitude_at("x", freq, 1e-6) * jnp.exp(-1j * 0.3))

    p0 = jnp.asarray([AMP, 0.4, 1.0])
    grad = jax.jit(jax.grad(line))
    g = grad(p0)
    steps = (1e-3 * AMP, 1e-4, 1e-4)
    for i, h in enumerate(steps):
        e = jnp.zeros(3).at[i].set(h)
        fd = (line(p0 + e) - line(p0 - e)) / (2 * h)
        assert_rel(float(g[i]), float(fd), 1e-6, f"d line / d p[{i}]")
    # Second order: the Hessian (forward over reverse) against central differences of the
    # gradient. The line is bilinear in the inner and ball amplitudes, so d2/da2 = 0 exactly;
    # the amplitude-phase and phase-phase terms are not.
    hess = np.asarray(jax.jacfwd(jax.grad(line))(p0))
    fd = np.stack([(grad(p0 + e) - grad(p0 - e)) / (2 * h) for h, e in zip(steps, np.diag(steps))])
    sc = np.asarray([AMP, 1.0, 1.0])  # in units of the amplitude, the phase, the damping scale
    hs, fs = hess * np.outer(sc, sc), fd * np.outer(sc, sc)
    assert np.max(np.abs(hs - fs)) < 1e-5 * np.max(np.abs(hs)), (hs, fs)
    assert abs(hs[0, 0]) < 1e-9 * abs(hs[0, 1])  # bilinear in the two amplitudes
    assert abs(float(hess[1, 1])) > 0 and abs(float(hess[0, 1])) > 0


def test_says_where_it_does_not_hold(sm):
    # 12 um of ball waviness on the paper's preload: the series residual is far above 0.1.
    with pytest.raises(SolverError, match="series|contact"):
        bj.spectral_response(sm, case1(amp=12e-6))
    bad = bj.spectral_response(sm, case1(amp=12e-6), throw=False)
    assert bad.result in (RESULTS.series_not_converged, RESULTS.contact_lost)
    with pytest.raises(ValueError, match="order"):
        bj.spectral_response(sm, case1(), order=3)
    with pytest.raises(ValueError, match="series_rtol"):
        bj.spectral_response(sm, case1(), series_rtol=0.0)


def test_refuses_too_few_balls():
    b = bj.BallBearing.from_mm(4, 22.23, 125.26, 11.63, 11.63, 0.43)
    sp = bj.Spindle.two_bearing(
        bj.presets.jang_jeong_2004_rotor(), b, span=0.08, preload=2e3, speed_rpm=1e4
    )
    with pytest.raises(ValueError, match="needs >= 5"):
        bj.spectral_model(sp)


@pytest.mark.slow
def test_monte_carlo_spectral_matches_time_solve_in_every_band():
    """The issue's case: a 15-ball pair at 20000 rpm, 2 % modal damping, random inner-race
    (orders 2-20, 0.1 um) and ball waviness with 0.1 um oversize. One reference: 0.4 s records
    of the time solve started on the steady state (`simulate_options={"y0": "steady"}`), read
    as they are. Against it, in every band of every channel: the time solve's defaults
    (`levels="steady"`: a 20 ms record started on the engine's state, its leakage corrected
    by the engine's lines) within 1 %; the engine's levels, read as the same record
    (`levels="record"`) or as the steady state (the default), within 3 %, where the
    first-order path is 99 % low in the medium bands. Then the engine's refusal, answered by
    the time solve bit for bit."""
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    law = bj.OrderLaw(tuple(range(2, 21)), "rayleigh", 0.1e-6)
    dist = bj.WavinessDistribution(
        15, inner_radial=law, balls=bj.OrderLaw((2, 3, 4), "rayleigh", 0.1e-6), oversize_std=0.1e-6
    )
    kw = dict(duration=0.4, transient=0.0, levels="record", progress=False)
    ref = bj.monte_carlo(model, (dist, None), 2, 5, simulate_options={"y0": "steady"}, **kw)
    spec = bj.monte_carlo(model, (dist, None), 2, 5, method="spectral", **kw)
    st = bj.monte_carlo(model, (dist, None), 2, 5, progress=False)
    es = bj.monte_carlo(model, (dist, None), 2, 5, method="spectral", progress=False)
    lin = bj.monte_carlo(model, (dist, None), 2, 5, method="linear", progress=False)
    assert st.spec.duration == 0.02 and st.spec.transient == 0.0
    assert np.all(ref.success) and np.all(st.success) and np.all(spec.table["result"] == 0)
    assert np.all(st.table["fallback"] == 0) and np.all(spec.table["fallback"] == 0)
    cols = [c for c in ref.table if ".velocity_" in c or ".force_" in c]

    def worst(res):
        return max(np.max(np.abs(res.table[c] / ref.table[c] - 1)) for c in cols)

    # The time solve's steady levels: 0.68 % on experiments/mc_record_convergence.py's 3
    # samples, where the old defaults, 10 ms after 5 ms from rest, were up to 49x off. The
    # engine 2.3 % in the medium bands, which hold only second-order lines (it lacks the third
    # order), and <= 0.05 % in the bands its first-order lines fill.
    assert worst(st) < 1e-2, worst(st)
    assert worst(spec) < 3e-2 and worst(es) < 3e-2, (worst(spec), worst(es))
    med = "b0.velocity_radial.medium"
    assert np.all(lin.table[med] < 0.1 * ref.table[med])
    # 6x the waviness: the series residual is 0.21 (series_not_converged), the engine refuses
    # the samples, which start at rest and are read after the settle time: the same program
    # for both methods, so the same bits. With 10 % modal damping, so that the settle time is
    # 54 ms, not 270 ms (at 2 % these two studies took 520 of this test's 700 s), and the
    # same sample count and seed as `st` and `es`, whose programs they reuse (the damping is
    # a traced value).
    big = bj.WavinessDistribution(
        15,
        inner_radial=bj.OrderLaw(tuple(range(2, 21)), "rayleigh", 0.6e-6),
        balls=bj.OrderLaw((2, 3, 4), "rayleigh", 0.6e-6),
        oversize_std=0.6e-6,
    )
    damped = bj.prepare(sp, damping=bj.modal_damping(sp, 0.1))
    fb = bj.monte_carlo(damped, (big, None), 2, 5, method="spectral", progress=False)
    tb = bj.monte_carlo(damped, (big, None), 2, 5, progress=False)
    assert np.all(fb.table["fallback"] == 1) and np.all(tb.table["fallback"] == 1)
    assert fb.spec.settle == tb.spec.settle > 0.05
    for c in cols:
        assert np.array_equal(fb.table[c], tb.table[c]), c


def test_time_monte_carlo_reads_the_steady_state_through_the_engine(sm):
    """The time solve's default levels (`levels="steady"`) on the paper's spindle: every
    sample starts on the engine's state, and the record's leakage (a 10 ms record: 10
    bins in the lower band) is corrected by the engine's lines, so the band levels and lines
    land on the steady state's, which the engine computes without a record, to 1e-4 where
    the engine holds (bands at or above 1e-2 of their channel's strongest). An independent
    check against long records: the slow test above."""
    dist = bj.WavinessDistribution(
        16,
        inner_radial=bj.OrderLaw((15, 16, 17), "rayleigh", AMP),
        balls=bj.OrderLaw((2, 4), "rayleigh", AMP),
    )
    kw = dict(duration=0.01, sample_rate=10_000.0, bands=[(50.0, 1000.0), (1000.0, 5000.0)])
    t = bj.monte_carlo(sm, (dist, None), 2, 3, progress=False, **kw)  # sm reused
    e = bj.monte_carlo(sm, (dist, None), 2, 3, method="spectral", progress=False, **kw)
    assert t.spec.levels == "steady" and t.spec.transient == 0.0
    assert np.all(t.success) and np.all(t.table["fallback"] == 0)
    raw = bj.monte_carlo(sm.model, (dist, None), 2, 3, levels="record", transient=0.0,
                         progress=False, **kw)  # fmt: skip
    # A record too short even for the steady levels' correction is warned about (2 bins).
    with pytest.warns(UserWarning, match="fewer than 4"):
        study_setup(sm.model, sm, (dist, None), "time", "steady", 0.002, None, 10_000.0,
                    kw["bands"], "hann", None)  # fmt: skip
    worst_raw = 0.0
    for c in t.levels():
        if c.endswith("min_contact_load"):
            continue
        x, r = t.table[c], e.table[c]
        if ".line." in c:  # measured <= 1.6e-4
            np.testing.assert_allclose(x, r, rtol=1e-3, err_msg=c)
        elif np.all(r > 1e-2 * e.table[c.rsplit(".", 1)[0] + ".band1"].max()):
            np.testing.assert_allclose(x, r, rtol=1e-3, err_msg=c)  # measured <= 1e-4
            worst_raw = max(worst_raw, float(np.max(np.abs(raw.table[c] / r - 1))))
    # The same record from rest, read as it is, is 30 % low in the lower radial bands (the
    # transient, the leakage). Weaker bands (the axial lower bands, 3e-4-4e-3 of the upper)
    # hold what the engine lacks: there the time solve's steady levels are its own (measured:
    # a 40 ms record reads them within 0.5 % of this 10 ms one, 8-50 % off the engine).
    assert worst_raw > 0.2, worst_raw


@pytest.mark.slow
def test_monte_carlo_sensitivity_through_the_engine_matches_central_differences(sm):
    """d mean(band level) / d(tolerance) by `sensitivity(method="spectral")`: the pathwise
    derivative through the sampled waviness, the second-order series and the band levels of
    the record, against central differences of `monte_carlo(method="spectral")` at the same
    keys. The radial low band of the paper's spindle holds no first-order line of these
    orders: its level, and its derivative, are second order."""
    dist = bj.WavinessDistribution(
        16,
        inner_radial=bj.OrderLaw((15, 16, 17), "rayleigh", AMP),
        balls=bj.OrderLaw((2, 4), "rayleigh", AMP),
    )
    kw = dict(duration=0.02, transient=0.0, sample_rate=20_000.0, levels="record")
    column = "b0.velocity_radial.low"
    n = 4
    value, grad, rows = bj.sensitivity(sm, (dist, None), column, n, 1, method="spectral", **kw)

    def mean(d):
        mc = bj.monte_carlo(sm, (d, None), n, 1, method="spectral", progress=False, **kw)
        assert np.all(mc.table["result"] == 0)
        return float(np.mean(mc.table[column]))

    assert value == pytest.approx(mean(dist), rel=1e-10)
    g_balls = np.asarray(grad[0].balls.scale)
    g_inner = np.asarray(grad[0].inner_radial.scale)
    assert np.max(np.abs(g_balls)) > 0 and np.max(np.abs(g_inner)) > 0
    h = 1e-4 * AMP
    for part, i, g in (
        ("balls", 0, g_balls[0]),
        ("balls", 1, g_balls[1]),
        ("inner", 1, g_inner[1]),
    ):
        law = dist.balls if part == "balls" else dist.inner_radial
        sc = np.asarray(law.scale, float) * np.ones(len(law.orders))

        def moved(dx, law=law, sc=sc, i=i, part=part):
            s2 = sc.copy()
            s2[i] += dx
            new = eqx.tree_at(lambda x: x.scale, law, jnp.asarray(s2))
            where = (lambda d: d.balls) if part == "balls" else (lambda d: d.inner_radial)
            return eqx.tree_at(where, dist, new)

        fd = (mean(moved(h)) - mean(moved(-h))) / (2 * h)
        assert g == pytest.approx(fd, rel=1e-5, abs=1e-7 * abs(value) / AMP), (part, i, g, fd)
