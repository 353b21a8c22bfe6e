"""Rotor dynamics: waviness lines of Table 3 in the right place and direction, linearity,
vmap/jit consistency, gradients through the whole solve, the RKF45 tableau."""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel

import bearingjax as bj
import bearingjax.internal as bji

Z = 16
DURATION, TRANSIENT, RATE = 0.05, 0.03, 10_000.0
OUTER, INNER, BALL = (5, 15, 16, 17), (1, 15, 16, 17), (2, 4)


def universal(n_balls, amps=None, ball_phases=None, oversize=None, outer=OUTER, inner=INNER):
    """One waviness structure holding every order the tests need (so one compile serves all);
    `amps` maps (component, order) -> amplitude (m)."""
    amps = amps or {}
    race = lambda comp, orders: bj.RaceWaviness(  # noqa: E731
        orders, jnp.array([amps.get((comp, o), 0.0) for o in orders]), jnp.zeros(len(orders))
    )
    ph = (
        np.random.default_rng(3).uniform(0, 2 * np.pi, (n_balls, 2))
        if ball_phases is None
        else ball_phases
    )
    ba = np.zeros((n_balls, 2))
    for i, o in enumerate(BALL):
        ba[:, i] = amps.get(("ball", o), 0.0)
    return bj.Waviness(
        n_balls,
        inner_radial=race("inner", inner),
        outer_radial=race("outer", outer),
        balls=bj.BallWaviness(BALL, jnp.asarray(ba), jnp.asarray(ph)),
        oversize=jnp.zeros(n_balls) if oversize is None else jnp.asarray(oversize),
    )


def damped_model(spindle, zeta=0.05):
    """The paper's spindle with 5 % modal-like damping so that start-up transients die out
    within the discarded transient (the paper's own numerical damping leaves rocking undamped)."""
    m0 = bj.prepare(spindle)
    k, m = np.diag(np.asarray(m0.stiffness)), np.diag(np.asarray(spindle.rotor.mass_matrix))
    return bj.prepare(spindle, damping=jnp.diag(jnp.asarray(2 * zeta * np.sqrt(k * m))))


@pytest.fixture(scope="module")
def model(paper_spindle):
    return damped_model(paper_spindle)


def run(model, w0, n_balls=Z, **kw):
    kw = {"duration": DURATION, "transient": TRANSIENT, "sample_rate": RATE, **kw}
    return bj.simulate(model, (w0, universal(n_balls)), **kw)


def spectra(res, k=0):
    dt = float(res.dt)
    return (
        bj.amplitude_spectrum(res.loads[:, k, 0], dt),
        bj.amplitude_spectrum(res.loads[:, k, 2], dt),
    )


def strongest(spec, fmax=4000.0):
    f, a = spec.frequencies, spec.amplitudes
    sel = (f > 2.5 * spec.resolution) & (f < fmax)
    i = np.argmax(np.where(sel, a, 0))
    return f[i], a[i]


def test_no_waviness_rotor_stays_at_equilibrium(model):
    res = run(model, universal(Z), transient=0.0)
    assert np.max(np.abs(np.asarray(res.q))) < 1e-14  # m, rad
    loads = np.asarray(res.loads)
    rel = np.max(np.abs(loads - loads[0])) / np.max(np.abs(loads[0]))
    assert rel < 1e-9, rel


def ctx(model):
    return bj.line_contexts(model)[0]


TABLE3 = [
    # (component, order, oversize?, direction, frequency function)
    ("outer", 15, "radial", lambda c: Z * c.cage_frequency),
    ("outer", 16, "axial", lambda c: Z * c.cage_frequency),
    ("outer", 17, "radial", lambda c: Z * c.cage_frequency),
    ("inner", 1, "radial", lambda c: c.shaft_frequency),
    (
        "inner",
        15,
        "radial",
        lambda c: Z * (c.shaft_frequency - c.cage_frequency) - c.shaft_frequency,
    ),
    ("inner", 16, "axial", lambda c: Z * (c.shaft_frequency - c.cage_frequency)),
    (
        "inner",
        17,
        "radial",
        lambda c: Z * (c.shaft_frequency - c.cage_frequency) + c.shaft_frequency,
    ),
    ("ball", 2, "axial", lambda c: 2 * c.ball_spin_frequency),
    ("ball", 4, "axial", lambda c: 4 * c.ball_spin_frequency),
]


@pytest.mark.parametrize(
    "comp, order, direction, freq", TABLE3, ids=[f"{c}-{o}" for c, o, _, _ in TABLE3]
)
def test_table3_principal_line(model, comp, order, direction, freq):
    res = run(model, universal(Z, {(comp, order): 1e-6}))
    fr, fz = spectra(res)
    f0 = freq(ctx(model))
    spec, other = (fz, fr) if direction == "axial" else (fr, fz)
    f_peak, a_peak = strongest(spec)
    assert abs(f_peak - f0) <= spec.resolution, (f_peak, f0)
    # The line lies in the predicted direction: stronger there than in the other direction.
    assert spec.amplitude_at(f0) > 3 * other.amplitude_at(f0), (
        spec.amplitude_at(f0),
        other.amplitude_at(f0),
    )
    # The predicted table agrees with the library's own line generator.
    predicted = [
        ln.frequency
        for ln in bj.principal_lines(ctx(model), comp, order, 1)
        if ln.direction == direction
    ]
    assert min(abs(p - f0) for p in predicted) < 1e-6


def test_ball_waviness_radial_sidelines_need_differing_balls(model):
    c = ctx(model)
    fb, fc = c.ball_spin_frequency, c.cage_frequency
    rand = run(model, universal(Z, {("ball", 2): 1e-6}))
    same = run(model, universal(Z, {("ball", 2): 1e-6}, ball_phases=np.zeros((Z, 2))))
    fr_rand, _ = spectra(rand)
    fr_same, fz_same = spectra(same)
    # Random phases: the strongest radial line is 2 f_b +- f_c (Table 3).
    f_peak, _ = strongest(fr_rand)
    assert min(abs(f_peak - (2 * fb - fc)), abs(f_peak - (2 * fb + fc))) <= fr_rand.resolution
    # Identical balls: their radial forces cancel around the pitch circle; only axial 2 f_b.
    assert fr_same.amplitude_at(2 * fb - fc) < 1e-3 * fr_rand.amplitude_at(2 * fb - fc)
    assert abs(strongest(fz_same)[0] - 2 * fb) <= fz_same.resolution


def test_oversized_ball_gives_cage_line(model):
    ov = np.zeros(Z)
    ov[0] = 1e-6
    res = run(model, universal(Z, oversize=ov))
    fr, _ = spectra(res)
    f_peak, _ = strongest(fr)
    assert abs(f_peak - ctx(model).cage_frequency) <= fr.resolution


def test_unlisted_order_gives_no_line(model):
    fr5, fz5 = spectra(run(model, universal(Z, {("outer", 5): 1e-6})))
    fr16, fz16 = spectra(run(model, universal(Z, {("outer", 16): 1e-6})))
    listed = strongest(fz16)[1]
    # Outer race l = 5 with Z = 16 is not in Table 3: nothing within 60 dB of a listed order.
    assert max(strongest(fr5)[1], strongest(fz5)[1]) < 1e-3 * listed


def test_linearity_small_waviness(model):
    f0 = Z * (ctx(model).shaft_frequency - ctx(model).cage_frequency)
    a1 = spectra(run(model, universal(Z, {("inner", 16): 1e-6})))[1].amplitude_at(f0)
    a2 = spectra(run(model, universal(Z, {("inner", 16): 0.5e-6})))[1].amplitude_at(f0)
    assert_rel(a2 / a1, 0.5, 0.02, "halving the amplitude halves the line")


@pytest.mark.slow
def test_other_ball_count():
    """A 12-ball bearing: the inner race l = Z + 1 line at Z (f - f_c) + f, radial."""
    b = bj.BallBearing.from_mm(12, 15.875, 80.0, 8.26, 8.26, 0.2)
    sp = bj.Spindle.two_bearing(bj.Rotor(2.0, 6e-3, 3e-3), b, 0.1, 3e3, 12_000.0)
    m = damped_model(sp)
    c = bj.line_contexts(m)[0]
    z = 12
    res = bj.simulate(
        m,
        (
            universal(z, {("inner", 13): 1e-6}, outer=(5,), inner=(12, 13)),
            universal(z, outer=(5,), inner=(12, 13)),
        ),
        duration=DURATION,
        transient=TRANSIENT,
        sample_rate=RATE,
    )
    fr, fz = spectra(res)
    f0 = z * (c.shaft_frequency - c.cage_frequency) + c.shaft_frequency
    assert abs(strongest(fr)[0] - f0) <= fr.resolution
    assert fr.amplitude_at(f0) > 3 * fz.amplitude_at(f0)


@pytest.mark.slow
def test_vmap_equals_loop_and_jit(model):
    amps = [1e-6, 0.4e-6, 0.7e-6]
    ws = [universal(Z, {("inner", 16): a, ("ball", 2): 0.5 * a}) for a in amps]
    other = universal(Z)
    # Batched arithmetic rounds differently and moves the step-size controller's choices, so
    # loop and vmap agree to the integration tolerance: take it tight.
    kw = dict(duration=0.01, transient=0.0, sample_rate=RATE, rtol=1e-10, atol=1e-12)
    loop = [np.asarray(bj.simulate(model, (w, other), **kw).loads) for w in ws]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *ws)
    batched = jax.vmap(lambda w: bj.simulate(model, (w, other), throw=False, **kw).loads)(stacked)
    for i in range(len(amps)):
        dyn = np.ptp(loop[i], axis=0)  # the waviness-induced part of each load
        err = np.max(np.abs(np.asarray(batched[i]) - loop[i]), axis=0)
        assert np.all(err <= 1e-6 * dyn + 1e-9), (err, dyn)
    jitted = eqx.filter_jit(lambda w: bj.simulate(model, (w, other), **kw).loads)(ws[0])
    err = np.max(np.abs(np.asarray(jitted) - loop[0]), axis=0)
    assert np.all(err <= 1e-6 * np.ptp(loop[0], axis=0) + 1e-9), err
    # The vector field itself: jitted and dispatched op by op agree.
    y = jnp.asarray(np.random.default_rng(0).normal(size=10))
    a = jax.jit(bji.vector_field)(1e-3, y, (model, (ws[0], other)))
    b = bji.vector_field(1e-3, y, (model, (ws[0], other)))
    np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=1e-10)


def _line(model, amp_left, phase_right, duration=0.02, transient=0.005):
    """|rotor z| at Z(f - f_c) with inner-race l = 16 on both bearings: the axial forces of the
    two bearings combine, so the line depends on the right bearing's phase."""
    wl = bj.Waviness(Z, inner_radial=bj.RaceWaviness((16,), jnp.stack([amp_left]), jnp.zeros(1)))
    wr = bj.Waviness(
        Z, inner_radial=bj.RaceWaviness((16,), jnp.array([1e-6]), jnp.stack([phase_right]))
    )
    res = bj.simulate(
        model,
        (wl, wr),
        duration=duration,
        transient=transient,
        sample_rate=RATE,
        rtol=1e-10,
        atol=1e-12,
    )
    x = res.q[:, 2] - jnp.mean(res.q[:, 2])
    n = x.shape[0]
    w = jnp.hanning(n)
    c = bj.line_contexts(model)[0]
    f0 = Z * (c.shaft_frequency - c.cage_frequency)
    t = jnp.arange(n, dtype=float) / RATE
    ph = 2 * jnp.pi * f0 * t
    re, im = jnp.sum(x * w * jnp.cos(ph)), -jnp.sum(x * w * jnp.sin(ph))
    return jnp.sqrt(re**2 + im**2) * 2 / jnp.sum(w) * 1e9  # |DFT at f0| in nm


@pytest.mark.slow
def test_gradient_of_line_amplitude_through_solve(model):
    a0, p0 = 1e-6, 1.0
    g_a, g_p = jax.grad(_line, argnums=(1, 2))(model, a0, p0)
    ha, hp = 1e-3 * a0, 1e-3
    fd_a = (_line(model, a0 + ha, p0) - _line(model, a0 - ha, p0)) / (2 * ha)
    fd_p = (_line(model, a0, p0 + hp) - _line(model, a0, p0 - hp)) / (2 * hp)
    assert_rel(g_a, fd_a, 1e-4, "d line / d amplitude")
    assert_rel(g_p, fd_p, 1e-4, "d line / d phase")
    assert abs(float(g_p)) > 1e-3 * abs(float(g_a)) * a0  # the phase matters here


def test_rkf45_is_fourth_order():
    # y' = -y + cos t, y(0) = 0: y = (sin t + cos t - e^-t) / 2.
    term = diffrax.ODETerm(lambda t, y, a: -y + jnp.cos(t))
    exact = 0.5 * (np.sin(2.0) + np.cos(2.0) - np.exp(-2.0))
    errs = []
    for h in (0.1, 0.05, 0.025):
        sol = diffrax.diffeqsolve(
            term,
            bj.RKF45(),
            0.0,
            2.0,
            h,
            jnp.asarray(0.0),
            stepsize_controller=diffrax.ConstantStepSize(),
        )
        errs.append(abs(float(sol.ys[-1]) - exact))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 3.8) & (orders < 4.3)), orders
    # and adaptively it reaches a tolerance
    sol = diffrax.diffeqsolve(
        term,
        bj.RKF45(),
        0.0,
        2.0,
        0.1,
        jnp.asarray(0.0),
        stepsize_controller=diffrax.PIDController(rtol=1e-10, atol=1e-12),
    )
    assert abs(float(sol.ys[-1]) - exact) < 1e-8


def test_waviness_matches_equations():
    r = bj.RaceWaviness((3, 16), jnp.array([1e-6, 2e-6]), jnp.array([0.3, -1.0]))
    psi = jnp.linspace(0, 2 * np.pi, 7)
    expect = 1e-6 * np.cos(3 * psi + 0.3) + 2e-6 * np.cos(16 * psi - 1.0)
    np.testing.assert_allclose(np.asarray(r.at(psi)), expect, rtol=1e-12, atol=1e-20)
    # Eqs 5-6: the outer contact is half a ball turn ahead: w_o = (-1)^l w_i.
    bw = bj.BallWaviness((3,), jnp.full((4, 1), 1e-6), jnp.zeros((4, 1)))
    wi, wo = bw.at(0.7)
    np.testing.assert_allclose(np.asarray(wo), -np.asarray(wi), rtol=1e-12)
    bw2 = bj.BallWaviness((2,), jnp.full((4, 1), 1e-6), jnp.zeros((4, 1)))
    wi, wo = bw2.at(0.7)
    np.testing.assert_allclose(np.asarray(wo), np.asarray(wi), rtol=1e-12)
    with pytest.raises(ValueError, match="orders must be integers >= 1"):
        bj.RaceWaviness((0,), jnp.zeros(1), jnp.zeros(1))
    with pytest.raises(ValueError, match="must have shape"):
        bj.RaceWaviness((1, 2), jnp.zeros(1), jnp.zeros(2))


def test_paper_phase_convention():
    l = bj.Waviness(
        Z,
        inner_radial=bj.RaceWaviness.single(16, 1e-6, 0.4),
        inner_axial=bj.RaceWaviness.single(16, 1e-6, 0.4),
    )
    r = bj.Waviness(
        Z,
        inner_radial=bj.RaceWaviness.single(16, 1e-6, 2.0),
        inner_axial=bj.RaceWaviness.single(16, 1e-6, 2.0),
    )
    _, r2 = bj.paper_phase_convention(l, r)
    assert float(r2.inner_radial.phases[0]) == pytest.approx(0.4)
    assert float(r2.inner_axial.phases[0]) == pytest.approx(0.4 + np.pi)


# Slow (compiles a simulation for max_steps=20 alone): default suite under 5 min.
@pytest.mark.slow
def test_max_steps_error_is_clear(model):
    with pytest.raises(RuntimeError, match="max_steps"):
        bj.simulate(
            model,
            (universal(Z, {("inner", 16): 1e-6}), universal(Z)),
            duration=0.01,
            transient=0.0,
            sample_rate=RATE,
            max_steps=20,
        )
