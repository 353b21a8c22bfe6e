"""The frequency-domain first-order path (bearingjax._linear): its lines are Table 3's, its
forcing is the first derivative of the time solve's load function, its response matches the
Diffrax time solve at small waviness (phases included), its gradients match central
differences, and it refuses a linearisation that depends on the cage angle.

Sizes: the paper's spindle (Z = 16), 0.1 um waviness; one time solve of 0.02 s in the default
suite (started on the linear steady state, so no transient has to die out); the Table 3 cases
one by one, the paper's two cases and the amplitude sweep are marked slow.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax._results import RESULTS, SolverError

Z = 16
AMP = 0.1e-6
INNER, OUTER, BALL = (1, 15, 16, 17), (15, 16, 17), (2,)
COMPONENTS = ("inner_radial", "outer_radial", "inner_axial", "outer_axial")


def universal(amps=None, phases_seed=None, ball_phases=None, oversize=None):
    """One waviness structure per bearing holding every order the tests need (one compile for
    all); `amps` maps (component, order) -> amplitude (m); race phases random with
    `phases_seed` (else 0)."""
    amps = amps or {}
    rng = np.random.default_rng(0 if phases_seed is None else phases_seed)

    def race(comp, orders):
        a = jnp.asarray([amps.get((comp, o), 0.0) for o in orders])
        ph = (
            rng.uniform(0, 2 * np.pi, len(orders))
            if phases_seed is not None
            else np.zeros(len(orders))
        )
        return bj.RaceWaviness(orders, a, jnp.asarray(ph))

    ph = rng.uniform(0, 2 * np.pi, (Z, 1)) if ball_phases is None else jnp.asarray(ball_phases)
    ba = np.full((Z, 1), amps.get(("ball", 2), 0.0))
    return bj.Waviness(
        Z,
        inner_radial=race("inner_radial", INNER),
        outer_radial=race("outer_radial", OUTER),
        inner_axial=race("inner_axial", (16,)),
        outer_axial=race("outer_axial", (16,)),
        balls=bj.BallWaviness(BALL, jnp.asarray(ba), jnp.asarray(ph)),
        oversize=jnp.zeros(Z) if oversize is None else jnp.asarray(oversize, float),
    )


def damped_model(spindle, zeta=0.05):
    """The paper's spindle plus 5 % modal-like damping on the diagonal (as tests/test_dynamics.py),
    so start-up transients die within the discarded transient; one `prepare` compile."""
    m0 = bj.prepare(spindle)
    k, m = np.diag(np.asarray(m0.stiffness)), np.diag(np.asarray(spindle.rotor.mass_matrix))
    extra = jnp.diag(jnp.asarray(2 * zeta * np.sqrt(k * m)))
    return eqx.tree_at(lambda r: r.damping, m0, m0.damping + extra)


@pytest.fixture(scope="module")
def model(paper_spindle):
    return damped_model(paper_spindle)


@pytest.fixture(scope="module")
def lin(model):
    return bj.linearise(model)


def fit_lines(ts, x, freqs):
    """Complex amplitudes ``A`` of ``x = c + sum Re(A e^{i 2 pi f t})`` at the known `freqs` by
    least squares (exact for a record that holds only these lines)."""
    ts, x = np.asarray(ts), np.asarray(x)
    cols = [np.ones_like(ts)]
    for f in freqs:
        cols += [np.cos(2 * np.pi * f * ts), np.sin(2 * np.pi * f * ts)]
    coef = np.linalg.lstsq(np.stack(cols, axis=1), x, rcond=None)[0]
    return coef[1::2] - 1j * coef[2::2]


def line_frequencies(res, channels):
    fs = sorted({round(ln.frequency, 6) for ch in channels for ln in res.line_table(ch, 1e-6)})
    return np.asarray(fs)


def _scaled_kind(name):
    """("motion" | "load", scale): tilts and moments in m and N through the half span."""
    half_span = 0.04
    if name.startswith("theta"):
        return "motion", half_span
    if name[0] in "FM":
        return "load", (1 / half_span if name[0] == "M" else 1.0)
    return "motion", 1.0


def compare_with_time_solve(res, sim, rel_floor=0.05, channel_floor=1e-3):
    """Worst relative error of the principal lines between the linear response and a
    least-squares fit of the time solve at the same frequencies, and the worst time-domain error
    relative to each channel's peak-to-peak. Principal lines: those above `rel_floor` of their
    channel's strongest, in channels whose strongest line is above `channel_floor` of the
    strongest of its kind (loads, motions; moments and tilts through the half span): a channel
    that the waviness does not excite to first order holds only round-off and second-order terms."""
    chans = sim.channels()
    sig = res.signals(sim.ts)
    peak = {
        n: max((abs(ln.amplitude) for ln in res.line_table(n, 1e-6)), default=0.0) for n in chans
    }
    kind = {}
    for n, p in peak.items():
        k, scale = _scaled_kind(n)
        kind[k] = max(kind.get(k, 0.0), p * scale)
    worst_line, worst_time = 0.0, 0.0
    for name, x in chans.items():
        k, scale = _scaled_kind(name)
        if peak[name] * scale <= channel_floor * kind[k]:
            continue
        x = np.asarray(x)
        worst_time = max(worst_time, np.max(np.abs(x - np.asarray(sig[name]))) / np.ptp(x))
        table = res.line_table(name, 1e-6)
        freqs = line_frequencies(res, [name])
        fitted = fit_lines(sim.ts, x, freqs)
        for ln in table:
            if abs(ln.amplitude) < rel_floor * peak[name]:
                continue
            got = fitted[np.argmin(np.abs(freqs - ln.frequency))]
            worst_line = max(worst_line, abs(got - ln.amplitude) / abs(ln.amplitude))
    return worst_line, worst_time


def test_linearisation_is_time_invariant_and_matches_prepare(lin, model):
    assert lin.result == RESULTS.successful
    assert float(lin.variation) < 1e-10
    # The stiffness from the time solve's load function equals prepare's (rotor_stiffness).
    k = np.asarray(lin.stiffness).sum(axis=0)
    np.testing.assert_allclose(
        k, np.asarray(model.stiffness), rtol=1e-9, atol=1e-9 * np.max(np.abs(k))
    )
    # At the preloaded equilibrium the bearings' loads balance.
    total = np.asarray(lin.static_loads).sum(axis=0)
    assert np.max(np.abs(total)) < 1e-6 * np.max(np.abs(np.asarray(lin.static_loads)))


def test_refuses_cage_angle_dependent_linearisation(model):
    # A radial static displacement loads the balls unequally: the linearisation then depends on
    # the cage angle and the first-order path must not answer.
    q0 = jnp.asarray([5e-6, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(SolverError, match="cage angle"):
        bj.linearise(model, q0=q0)
    with pytest.raises(SolverError, match="cage angle"):
        bj.linear_response(model, (universal(), universal()), q0=q0)
    bad = bj.linearise(model, q0=q0, throw=False)
    assert bad.result == RESULTS.linearisation_not_time_invariant
    assert float(bad.variation) > 1e-4
    res = bj.linear_response(bad, (universal(), universal()), throw=False)
    assert res.result == RESULTS.linearisation_not_time_invariant


TABLE3 = (
    [("inner_radial", "inner", o) for o in INNER]
    + [("outer_radial", "outer", o) for o in OUTER]
    + [("inner_axial", "inner", 16), ("outer_axial", "outer", 16), ("ball", "ball", 2)]
)


def test_lines_are_table3(lin, model):
    """The ball sums of the derivation select exactly the principal lines of Table 3 (for every
    order i Z, i Z +- 1 of the structure), in the direction Table 3 gives."""
    c = bj.line_contexts(model)[0]
    for key, comp, order in TABLE3:
        w = universal({(key, order): AMP}, phases_seed=1)
        res = bj.linear_response(lin, (w, universal()))
        got = {}
        for ch in res.channels():
            for ln in res.line_table(ch, 1e-9):
                if abs(ln.amplitude) > 0:
                    got.setdefault(round(ln.frequency, 6), set()).add(ln.line.direction)
        expect = {}
        for ln in bj.principal_lines(c, comp, order, 3):
            if "*" in ln.label or ln.label == "C":  # harmonics and ball's C are higher order
                continue
            expect.setdefault(round(ln.frequency, 6), set()).add(ln.direction)
        assert set(got) == set(expect), (comp, order, got, expect)
        for f, dirs in expect.items():
            assert dirs <= got[f], (comp, order, f, dirs, got[f])


def test_forcing_is_first_derivative_of_time_solve_loads(lin, model):
    """The lines' forcing at q = 0 equals the derivative w.r.t. the waviness amplitude of the
    time solve's own load function at random instants (phases: t = 0 is the same instant)."""
    amps = {
        ("inner_radial", 15): AMP,
        ("inner_radial", 16): AMP,
        ("outer_radial", 17): AMP,
        ("inner_axial", 16): AMP,
        ("outer_axial", 16): AMP,
        ("ball", 2): AMP,
    }
    ov = np.zeros(Z)
    ov[[2, 5]] = [AMP, -0.5 * AMP]
    ws = (universal(amps, phases_seed=2, oversize=ov), universal(amps, phases_seed=3))
    res = bj.linear_response(lin, ws)
    ts = jnp.asarray(np.random.default_rng(0).uniform(0.0, 0.05, 5))

    @eqx.filter_jit
    def first_order(ws, t):
        f = lambda e: bji.bearing_loads_at(model, t, jnp.zeros(5), scaled(ws, e))[0]  # noqa: E731
        return jax.jvp(f, (jnp.zeros(()),), (jnp.ones(()),))[1]  # d loads / d e at e = 0

    # Loads at q = 0 per bearing: the forcing lines of that bearing (bearing index per line).
    bearing = np.asarray([s[4] for s in res.sources])
    for t in ts:
        got = np.asarray(first_order(ws, t))
        rot = np.exp(2j * np.pi * np.asarray(res.frequencies) * float(t))
        for k in range(2):
            sel = bearing == k
            pred = np.real(rot[sel] @ np.asarray(res.forcing)[sel])
            scale = np.max(np.abs(got[k]))
            np.testing.assert_allclose(pred, got[k], atol=1e-9 * scale)


def scaled(ws, e):
    """Every amplitude (races, balls, oversize) times `e`; phases kept."""

    def one(w):
        get = lambda w: (
            w.inner_radial.amplitudes,
            w.outer_radial.amplitudes,  # noqa: E731
            w.inner_axial.amplitudes,
            w.outer_axial.amplitudes,
            w.balls.amplitudes,
            w.oversize,
        )
        return eqx.tree_at(get, w, tuple(e * x for x in get(w)))

    return tuple(one(w) for w in ws)


def test_matches_time_solve_small_waviness(lin, model):
    """Every component at once at 0.1 um with random phases, against `simulate` started on the
    linear steady state: principal lines within 1 %, signals within 1 % of peak-to-peak."""
    amps = {
        ("inner_radial", 15): AMP,
        ("inner_radial", 17): AMP,
        ("outer_radial", 16): AMP,
        ("inner_axial", 16): AMP,
        ("ball", 2): AMP,
    }
    # The oversize sits in the bearing without ball waviness: ball waviness gives a line at f_c
    # too, of second order (Table 3's C), which adds ~1 % to the oversize line at 0.1 um.
    ov = np.zeros(Z)
    ov[3] = AMP
    right = {("inner_radial", 1): AMP, ("inner_radial", 16): AMP, ("outer_axial", 16): AMP}
    ws = (universal(amps, phases_seed=4), universal(right, phases_seed=5, oversize=ov))
    res = bj.linear_response(lin, ws)
    sim = bj.simulate(
        model, ws, duration=0.03, transient=0.0, sample_rate=20_000.0, y0=res.state_at(0.0)
    )
    worst_line, worst_time = compare_with_time_solve(res, sim)
    print(f"mix: worst line {worst_line:.2e}, time {worst_time:.2e}")
    assert worst_line < 0.01, worst_line
    assert worst_time < 0.01, worst_time


def _line(lin, amp_left, phase_right, ball_phases, f_i, f_b):
    """|z| at `f_i` = Z (f - f_c) (inner race l = 16 on both bearings, relative phase) plus |F_x|
    of the left bearing at `f_b` = 2 f_b - f_c (ball waviness with the given phases)."""
    wl = universal({("inner_radial", 16): 1.0}, ball_phases=ball_phases)
    wl = eqx.tree_at(
        lambda w: (w.inner_radial.amplitudes, w.balls.amplitudes),
        wl,
        (wl.inner_radial.amplitudes * amp_left, jnp.full((Z, 1), AMP)),
    )
    wr = universal({("inner_radial", 16): AMP})
    wr = eqx.tree_at(
        lambda w: w.inner_radial.phases, wr, wr.inner_radial.phases.at[2].set(phase_right)
    )
    res = bj.linear_response(lin, (wl, wr))
    return res.amplitude_at("z", f_i) * 1e9 + res.amplitude_at("Fx[0]", f_b)


def test_gradients_match_central_differences(lin):
    c = bj.line_contexts(lin.model)[0]
    freqs = (
        jnp.asarray(Z * (c.shaft_frequency - c.cage_frequency)),
        jnp.asarray(2 * c.ball_spin_frequency - c.cage_frequency),
    )
    a0, p0 = jnp.asarray(AMP), jnp.asarray(1.0)
    bp = jnp.asarray(np.random.default_rng(6).uniform(0, 2 * np.pi, (Z, 1)))
    f = eqx.filter_jit(_line)
    g_a, g_p, g_b = jax.grad(f, argnums=(1, 2, 3))(lin, a0, p0, bp, *freqs)
    h = 1e-4
    fd_a = (f(lin, a0 * (1 + h), p0, bp, *freqs) - f(lin, a0 * (1 - h), p0, bp, *freqs)) / (
        2 * h * a0
    )
    fd_p = (f(lin, a0, p0 + h, bp, *freqs) - f(lin, a0, p0 - h, bp, *freqs)) / (2 * h)
    e = jnp.zeros((Z, 1)).at[4, 0].set(h)
    fd_b = (f(lin, a0, p0, bp + e, *freqs) - f(lin, a0, p0, bp - e, *freqs)) / (2 * h)
    assert_rel(g_a, fd_a, 1e-6, "d line / d amplitude")
    assert_rel(g_p, fd_p, 1e-6, "d line / d phase")
    assert_rel(g_b[4, 0], fd_b, 1e-6, "d line / d ball phase")
    assert abs(float(g_p)) > 1e-3 * abs(float(g_a)) * AMP  # the relative phase matters


def test_vmap_and_jit_equal_single_calls(lin):
    rng = np.random.default_rng(7)
    ws = [
        universal({("inner_radial", 16): a, ("ball", 2): b}, phases_seed=8 + i)
        for i, (a, b) in enumerate(rng.uniform(0.05e-6, 0.2e-6, (3, 2)))
    ]
    other = universal()
    single = [np.asarray(bj.linear_response(lin, (w, other)).loads) for w in ws]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *ws)
    batched = eqx.filter_jit(
        jax.vmap(lambda w: bj.linear_response(lin, (w, other), throw=False).loads)
    )(stacked)
    for i in range(3):
        np.testing.assert_allclose(
            np.asarray(batched[i]), single[i], rtol=1e-12, atol=1e-12 * np.max(np.abs(single[i]))
        )
    jitted = eqx.filter_jit(lambda w: bj.linear_response(lin, (w, other)).loads)(ws[0])
    np.testing.assert_allclose(
        np.asarray(jitted), single[0], rtol=1e-12, atol=1e-12 * np.max(np.abs(single[0]))
    )


def test_line_spectrum_on_the_time_solve_grid(lin):
    ws = (universal({("inner_radial", 16): AMP, ("ball", 2): AMP}, phases_seed=9), universal())
    res = bj.linear_response(lin, ws)
    assert res.method == "linear" and "Tables 4-5" in res.omits
    duration, rate = 0.05, 10_000.0
    spec = res.spectrum("Fz[0]", duration, rate)
    assert isinstance(spec, bj.Spectrum) and spec.method == "linear" and spec.omits == res.omits
    ts = np.arange(int(duration * rate)) / rate
    ref = bj.amplitude_spectrum(np.asarray(res.signals(ts)["Fz[0]"]), 1 / rate)
    np.testing.assert_allclose(spec.frequencies, ref.frequencies)
    assert spec.amplitudes[0] == 0.0
    c = bj.line_contexts(lin.model)[0]
    f0 = Z * (c.shaft_frequency - c.cage_frequency)
    exact = float(res.amplitude_at("Fz[0]", f0))
    assert exact > 0
    assert_rel(spec.amplitude_at(f0), exact, 1e-12, "line at its nearest bin")
    assert_rel(spec.line_amplitude_at(f0), exact, 1e-12, "exact line amplitude")
    # A flattop spectrum of the sampled line signals reads the same amplitude between bins.
    flat = bj.amplitude_spectrum(np.asarray(res.signals(ts)["Fz[0]"]), 1 / rate, window="flattop")
    assert_rel(flat.amplitude_at(f0, bins=2), exact, 0.01, "flattop of the line signals")
    labels = {ln.label for ln in spec.lines}
    assert {"I", "B"} <= labels


# ---- slow: each Table 3 case, the paper's two cases, and the amplitude sweep ----------------

SLOW = dict(duration=0.05, transient=0.03, sample_rate=20_000.0)


@pytest.mark.slow
@pytest.mark.parametrize(
    "key, comp, order",
    TABLE3 + [("oversize", "oversize", 1)],
    ids=[f"{k}-{o}" for k, _, o in TABLE3] + ["oversize"],
)
def test_table3_case_against_time_solve(lin, model, key, comp, order):
    """Each case alone, started from rest (the damping removes the start-up transient)."""
    if key == "oversize":
        ov = np.zeros(Z)
        ov[0] = AMP
        w = universal(oversize=ov)
    else:
        w = universal({(key, order): AMP}, phases_seed=10)
    ws = (w, universal())
    res = bj.linear_response(lin, ws)
    sim = bj.simulate(model, ws, **SLOW)
    worst_line, worst_time = compare_with_time_solve(res, sim)
    print(f"{key} {order}: worst line {worst_line:.2e}, time {worst_time:.2e}")
    assert worst_line < 0.01, worst_line


@pytest.mark.slow
@pytest.mark.parametrize("case", [1, 2])
def test_paper_cases_against_time_solve(lin, model, case):
    ws = bj.presets.jang_jeong_2004_case(case, amplitude=AMP)
    res = bj.linear_response(lin, ws)
    sim = bj.simulate(model, ws, **SLOW)
    worst_line, worst_time = compare_with_time_solve(res, sim)
    print(f"case {case}: worst line {worst_line:.2e}, time {worst_time:.2e}")
    assert worst_line < 0.01, worst_line


@pytest.mark.slow
def test_other_ball_count_lines_and_time_solve():
    """A 12-ball bearing: inner race l = Z + 1 gives the radial line Z (f - f_c) + f alone."""
    b = bj.BallBearing.from_mm(12, 15.875, 80.0, 8.26, 8.26, 0.2)
    sp = bj.Spindle.two_bearing(bj.Rotor(2.0, 6e-3, 3e-3), b, 0.1, 3e3, 12_000.0)
    model = damped_model(sp)
    z = 12
    w = bj.Waviness(z, inner_radial=bj.RaceWaviness.single(13, AMP, 0.7))
    ws = (w, bj.Waviness(z))
    res = bj.linear_response(model, ws)
    c = bj.line_contexts(model)[0]
    f0 = z * (c.shaft_frequency - c.cage_frequency) + c.shaft_frequency
    lines = res.line_table("Fx[0]")
    assert len(lines) == 1 and abs(lines[0].frequency - f0) < 1e-6 and lines[0].label == "I"
    sim = bj.simulate(
        model, ws, duration=0.03, transient=0.0, sample_rate=20_000.0, y0=res.state_at(0.0)
    )
    worst_line, worst_time = compare_with_time_solve(res, sim)
    print(f"Z = 12: worst line {worst_line:.2e}, time {worst_time:.2e}")
    assert worst_line < 0.01, worst_line
