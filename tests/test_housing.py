"""Housing bodies (`Spindle.housings`, `bearingjax._housing`): the outer ring of a bearing in a
body of its own, on springs to ground.

- refusals by name (bad housings, the frequency-domain paths, a wrong initial state);
- at rest, the stiffness over rotor and housings equals one assembled by hand from each
  bearing's own 5x5 stiffness (`bearing_stiffness`), to round-off: the balls act between the
  rotor and the housing with equal and opposite forces when nothing turns;
- the rigid-housing limit: the modes converge to the fixed-ring model's like `1/k_h` (the
  series in `k_b / k_h`), and the limit extrapolated from two stiffnesses is the fixed-ring
  model's to 1e-9;
- the time solve with housings follows the free response of the linearised two-body system
  (`expm` of the state matrix), the housings' displacement, velocity and acceleration, and
  the channels read the same signals;
- the vector field against the numpy reference's (`HousedReferenceRotor`);
- the first-order lines over rotor and housings (`linear_response`) against the time solve
  started on them, and in the rigid limit against the fixed ring's;
- the spectral engine's second-order lines over rotor and housings against the time solve,
  the rigid limit, and identification from the housings' velocity channels by the engine
  from a time-solve record with noise;
- the Monte Carlo's housing pickup by the time solve (steady levels through the engine) and
  by the engine.
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg
from test_spectral import case1, worst_line_errors

import bearingjax as bj
from bearingjax.internal import housed_matrices

HOUSING = bj.Housing.from_frequencies(2.0, 3000.0, 4000.0, 0.02)


def housed_spindle(spindle, housing=HOUSING):
    return eqx.tree_at(lambda s: s.housings, spindle, (housing, housing))


def test_housings_are_refused_by_name(paper_spindle):
    with pytest.raises(ValueError, match=r"Housing.mass \(kg\)"):
        bj.Housing(-1.0, 1e8, 1e8)
    with pytest.raises(ValueError, match="radial_damping"):
        bj.Housing(1.0, 1e8, 1e8, radial_damping=-1.0)
    with pytest.raises(ValueError, match="one Housing"):
        bj.Spindle(**{**vars_of(paper_spindle), "housings": (HOUSING,)})
    with pytest.raises(ValueError, match=r"housings\[1\] must be a Housing"):
        bj.Spindle(**{**vars_of(paper_spindle), "housings": (HOUSING, 3.0)})
    with pytest.raises(ValueError, match="rotating='inner'"):
        bj.Spindle(**{**vars_of(paper_spindle), "rotating": "outer", "housings": (HOUSING, None)})
    k = 2 * np.pi * 1e3
    h = bj.Housing.from_frequencies(3.0, 1e3, 2e3, 0.05)
    assert np.isclose(float(h.radial_stiffness), 3.0 * k**2, rtol=1e-14)
    assert np.isclose(float(h.axial_damping), 2 * 0.05 * np.sqrt(3.0 * 4 * k**2 * 3.0), rtol=1e-14)


def vars_of(spindle):
    return {f: getattr(spindle, f) for f in spindle.__dataclass_fields__}


@pytest.mark.slow
def test_stiffness_at_rest_is_the_bearings_between_rotor_and_housing(paper_spindle):
    """At 0 rpm the force of the balls on the outer ring is minus theirs on the inner ring, so
    the two-body stiffness is assembled from each bearing's 5x5 stiffness `K_k` (rotor
    coordinates) and the housing springs: `[[sum K_k, -K_k E], [-E^T K_k, E^T K_k E + k_h]]`,
    `E` the three translations. Then the rigid limit: the modes of housings 100x stiffer
    differ 100x less from the fixed ring's, and the Richardson limit of the two is the fixed
    ring's to 1e-9."""
    rest = paper_spindle.with_speed_rpm(0.0)
    m, g, k, _, _, result = housed_matrices(housed_spindle(rest))
    assert bj.RESULTS.successful == result
    kb = np.asarray(bj.bearing_stiffness(rest))
    want = np.zeros((11, 11))
    want[:5, :5] = kb.sum(axis=0)
    for j in range(2):
        s = slice(5 + 3 * j, 8 + 3 * j)
        want[:5, s] = -kb[j][:, :3]
        want[s, :5] = -kb[j][:3, :]
        want[s, s] = kb[j][:3, :3] + np.diag(np.asarray(HOUSING.stiffness))
    assert np.max(np.abs(k - want)) < 1e-9 * np.max(np.abs(want))
    assert np.allclose(m[5:, 5:], 2.0 * np.eye(6), rtol=0, atol=0) and not g.any()

    # The rigid limit, at the paper's speed (gyroscopic, centrifugal: the forces on the two
    # rings differ there).
    fixed = {md.name: md.frequency for md in bj.natural_frequencies(paper_spindle)}
    modes = {}
    for kh in (1e12, 1e14):
        stiff = bj.natural_frequencies(housed_spindle(paper_spindle, bj.Housing(2.0, kh, kh)))
        modes[kh] = {md.name: md.frequency for md in stiff if md.kind != "housing"}
        assert [md.kind for md in stiff].count("housing") >= 1
    assert set(modes[1e14]) == set(fixed)
    for name, f0 in fixed.items():
        e12, e14 = modes[1e12][name] - f0, modes[1e14][name] - f0
        assert abs(e14) < 1e-6 * f0, (name, e14)
        if abs(e12) > 1e-7 * f0:  # the modes the housings' give moves: as 1 / k_h
            assert 95 < e12 / e14 < 105, (name, e12, e14)
        richardson = modes[1e14][name] + (modes[1e14][name] - modes[1e12][name]) / 99
        assert abs(richardson - f0) < 1e-9 * f0, (name, richardson - f0)


@pytest.mark.slow
def test_time_solve_with_housings_follows_the_linearised_two_body_model(paper_spindle):
    """Perfect bearings at 10000 rpm, housing 0 knocked (an initial velocity of 0.1 mm/s
    radially and axially): the time solve's rotor and housing motion against the free
    response `exp(A t) y0` of `M z'' + (G + C) z' + K z = 0` over rotor and housings. The
    amplitudes (nm) are far inside the linear range; what is left is the Hertz contact's
    nonlinearity and the solver's tolerance."""
    sp = housed_spindle(paper_spindle)
    model = bj.prepare(sp)
    m, g, k, _, _, _ = housed_matrices(sp)
    c = np.zeros_like(m)
    c[:5, :5] = np.asarray(model.damping)
    c[5:, 5:] = np.diag(np.concatenate([np.asarray(HOUSING.damping)] * 2))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ (g + c)]])
    y0 = np.zeros(2 * n)
    y0[n + 5], y0[n + 7] = 1e-4, 1e-4  # housing 0: x' and z'
    res = bj.simulate(model, None, duration=0.004, transient=0.0, sample_rate=50_000.0, y0=y0)
    ts = np.asarray(res.ts)
    lin = np.stack([scipy.linalg.expm(a * t) @ y0 for t in ts])
    got = np.concatenate(
        [np.asarray(res.q), np.asarray(res.housing_q).reshape(len(ts), -1)], axis=1
    )
    for cols, name in ((slice(0, 5), "rotor"), (slice(5, n), "housings")):
        err = np.max(np.abs(got[:, cols] - lin[:, cols]))
        assert err < 2e-3 * np.max(np.abs(lin[:, cols])), (name, err)
    vel = np.asarray(res.housing_qdot).reshape(len(ts), -1)
    acc = np.asarray(res.housing_qddot).reshape(len(ts), -1)
    lin_acc = lin @ a.T
    assert np.max(np.abs(vel - lin[:, n + 5 :])) < 2e-3 * np.max(np.abs(lin[:, n + 5 :]))
    assert np.max(np.abs(acc - lin_acc[:, n + 5 :])) < 2e-3 * np.max(np.abs(lin_acc[:, n + 5 :]))
    # The channels and a sensor along a direction read the same.
    ch = res.channels()
    assert np.array_equal(np.asarray(ch["hvz[0]"]), vel[:, 2])
    assert np.array_equal(np.asarray(ch["hax[1]"]), acc[:, 3])
    d = np.array([1.0, 0.0, 1.0])
    np.testing.assert_allclose(
        np.asarray(res.housing_signal(0, "velocity", d)),
        (vel[:, 0] + vel[:, 2]) / np.sqrt(2),
        rtol=1e-12,
        atol=1e-18,
    )
    with pytest.raises(ValueError, match="shape \\(22,\\)"):
        bj.simulate(model, None, duration=0.004, y0=jnp.zeros(10))
    # The housings' springs carry the preload at rest: the balls' axial force on each
    # outer ring, +-P (the gyroscopic friction's axial share is 1e-6 of it).
    pre = np.asarray(model.housing_preload)
    np.testing.assert_allclose(np.abs(pre[:, 2]), float(sp.preload), rtol=1e-4)


@pytest.mark.slow
def test_housings_match_numpy_reference(paper_spindle):
    """The vector field over rotor and housings, with case 1's waviness at 10000 rpm, against
    the independent numpy implementation (`HousedReferenceRotor`: the balls between rotor and
    ring, the outer contact forces and friction on the ring, the springs' static share): two
    housings of different sizes, and one housed bearing beside a fixed one. The states are
    random (1 um, 1 um/ms in the scaled units) and realistic (0.1 um about the operating
    point)."""
    from bearingjax._reference_housing import HousedReferenceRotor

    wav = bj.presets.jang_jeong_2004_case(1)
    other = bj.Housing(5.0, 3e8, 8e8, radial_damping=200.0, axial_damping=90.0)
    vf = eqx.filter_jit(bj.internal.vector_field)
    rng = np.random.default_rng(2)
    for housings in ((HOUSING, other), (None, other)):
        model = bj.prepare(eqx.tree_at(lambda s: s.housings, paper_spindle, housings))
        ref = HousedReferenceRotor.from_model(model, wav)
        diff = np.abs(ref.housing_preload - np.asarray(model.housing_preload))
        assert np.max(diff) < 1e-10 * float(paper_spindle.preload), diff
        n = 5 + 3 * len(ref.housed)
        for scale in (1.0, 1.0, 0.1, 0.1):
            t = rng.uniform(0, 0.02)
            y = scale * rng.normal(size=2 * n)
            f_bj = np.asarray(vf(jnp.asarray(t), jnp.asarray(y), (model, wav)))
            f_np = ref.rhs(t, y)
            for part in (slice(0, n), slice(n, n + 5), slice(n + 5, 2 * n)):
                err = np.max(np.abs(f_np[part] - f_bj[part])) / np.max(np.abs(f_bj[part]))
                assert err < 1e-8, (housings[0] is None, part, err)


@pytest.mark.slow
def test_first_order_lines_with_housings_are_the_time_solves(paper_spindle):
    """`linear_response` over rotor and housings (the ring forces' sensitivities beside the
    rotor's): inner-race orders 15 and 16 at 0.05 um (radial and axial first-order lines) on
    the paper's spindle with 2 % modal damping. The time solve started on that steady state
    (`state_at(0)`, housings included) stays on it: rotor, housing and bearing-load signals
    within 0.5 % of their peak-to-peak over 20 ms (measured 0.03-0.19 %: second order in the
    waviness, and the solver's tolerance). A rigid housing gives the fixed ring's lines
    back."""
    sp = housed_spindle(paper_spindle)
    damping = bj.modal_damping(paper_spindle, 0.02)
    model = bj.prepare(sp, damping=damping)
    inner = bj.RaceWaviness((15, 16), jnp.asarray([0.05e-6, 0.05e-6]), jnp.asarray([0.3, 1.1]))
    wav = (bj.Waviness(16, inner_radial=inner), bj.Waviness(16, inner_axial=inner))
    res = bj.linear_response(model, wav)
    assert res.housing_q.shape == (res.q.shape[0], 2, 3)
    sim = bj.simulate(
        model, wav, duration=0.02, transient=0.0, sample_rate=40_000.0, y0=res.state_at(0.0)
    )
    ts = np.asarray(sim.ts)
    rot = np.exp(2j * np.pi * np.outer(ts, np.asarray(res.frequencies)))
    lin_u = np.real(rot @ np.asarray(res.housing_q).reshape(len(res.frequencies), -1))
    got_u = np.asarray(sim.housing_q).reshape(len(ts), -1)
    assert np.max(np.abs(got_u - lin_u)) < 5e-3 * np.ptp(lin_u), np.max(np.abs(got_u - lin_u))
    lin_sig, got_sig = res.signals(sim.ts), sim.channels()
    for name in ("x", "z", "theta_y", "Fx[0]", "Fz[1]"):
        a, b = np.asarray(lin_sig[name]), np.asarray(got_sig[name])
        assert np.max(np.abs(a - b)) < 5e-3 * np.ptp(a), name
    # The rigid limit, line by line.
    stiff = bj.prepare(housed_spindle(paper_spindle, bj.Housing(2.0, 1e14, 1e14)), damping=damping)
    fixed = bj.linear_response(bj.prepare(paper_spindle, damping=damping), wav)
    rigid = bj.linear_response(stiff, wav)
    scale = np.max(np.abs(np.asarray(fixed.q)))
    assert np.max(np.abs(np.asarray(rigid.q - fixed.q))) < 1e-5 * scale
    assert np.max(np.abs(np.asarray(rigid.housing_q))) < 1e-5 * scale


@pytest.fixture(scope="module")
def engine(paper_spindle):
    """The paper's spindle in two housings (2 % modal damping), case 1 at 0.1 um: the spectral
    engine's response and the time solve started on its steady state (`y0="steady"`)."""
    model = bj.prepare(housed_spindle(paper_spindle), damping=bj.modal_damping(paper_spindle, 0.02))
    sm = bj.spectral_model(model)
    res = bj.spectral_response(sm, case1())
    sim = bj.simulate(
        model, case1(), duration=0.03, transient=0.0, sample_rate=20_000.0, y0="steady"
    )
    return model, sm, res, sim


@pytest.mark.slow
def test_spectral_engine_with_housings_is_the_time_solves(paper_spindle, engine):
    """The engine's second order over rotor and housings (the Hessians in `(q, u_k)` of the
    loads on the rotor and the forces on the ring): every line above 1e-3 of its channel's
    strongest, on the rotor, the bearing loads and the housings, within 1e-3 of the time
    solve started on it (measured: first order 1.7e-5, second 8.3e-4 on the housings). With
    a 1e14 N/m housing the second-order lines are the fixed ring's (measured 2.9e-6)."""
    model, sm, res, sim = engine
    assert res.result == bj.RESULTS.successful and float(sm.terms.variation) < 1e-10
    assert res.housing_q.shape == (res.q.shape[0], 2, 3)
    assert 1e-3 < float(res.residual) < 3e-2  # the next order, as without housings
    labels = set()
    for chans in (("x", "z", "Fx[1]", "Fz[0]"), ("hx[0]", "hz[0]", "hy[1]", "hz[1]")):
        worst, got = worst_line_errors(res, sim, chans, 1e-3)
        assert worst[1] < 1e-3 and worst[2] < 1e-3, (chans, worst)
        labels |= got
    assert {"4f_b", "f_c-4f_b", "f_c+4f_b", "f_c", "16f_i-16f_c+2f_b"} <= labels, labels
    # The velocity and acceleration channels are the displacement's lines times i w, -w^2.
    for name in ("hvx[0]", "haz[1]"):
        a, b = np.asarray(res.signals(sim.ts)[name]), np.asarray(sim.channels()[name])
        assert np.max(np.abs(a - b)) < 5e-3 * np.ptp(b), name
    damping = bj.modal_damping(paper_spindle, 0.02)
    stiff = bj.prepare(housed_spindle(paper_spindle, bj.Housing(2.0, 1e14, 1e14)), damping=damping)
    rigid = bj.spectral_response(stiff, case1())
    fixed = bj.spectral_response(bj.prepare(paper_spindle, damping=damping), case1())
    n1 = bj.linear_response(sm.lin, case1()).q.shape[0]
    assert rigid.q.shape == fixed.q.shape
    second = np.abs(np.asarray(fixed.q[n1:]))
    assert np.max(np.abs(np.asarray(rigid.q[n1:] - fixed.q[n1:]))) < 3e-5 * np.max(second)


@pytest.mark.slow
def test_identify_from_housing_velocity_by_the_engine(engine):
    """The pickups on the housings (`hvx[0]`, `hvz[1]`), recorded by the time solve with 1 %
    noise per bin: the spectral engine fits case 1's two amplitudes (0.1 um) from 50 % off
    within 2 %, and the final check by the time solve agrees with the fit."""
    model, _, _, sim = engine
    ch = sim.channels()
    sig = {k: np.asarray(ch[k]) for k in ("hvx[0]", "hvz[1]")}
    meas = bj.MeasuredSpectrum.from_signals(sig, 20_000.0, is_complex=False)
    rng = np.random.default_rng(0)
    noisy = {k: v * (1 + 0.01 * rng.normal(size=v.shape)) for k, v in meas.channels.items()}
    meas = bj.MeasuredSpectrum(meas.frequencies, noisy, False, sample_rate=20_000.0)
    unknowns = [bj.Unknown(0, "balls", 2), bj.Unknown(1, "inner_radial", 16)]
    out = bj.identify(
        model, meas, unknowns, case1(), initial=[1.5e-7, 0.5e-7], transient=0.0,
        method="spectral", rtol=1e-6, atol=1e-8, progress=False,
    )  # fmt: skip
    assert out.converged and out.method == "spectral"
    np.testing.assert_allclose(out.values, [1e-7, 1e-7], rtol=0.02)
    assert max(out.check["difference"].values()) < 0.05, out.check["difference"]
    print(
        f"housing fit: {out.iterations} iterations, {out.values}, check {out.check['difference']}"
    )


@pytest.mark.slow
def test_monte_carlo_reads_the_housing_pickup(paper_spindle):
    """`monte_carlo` on a spindle with housings: each housed bearing gets the band levels of its
    housing's velocity (the pickup on the housing). The time solve's steady levels (through
    the engine) against the first-order lines of the same samples (`linear_response`, exact
    and leakage-free): the medium bands, which hold the first-order lines of inner-race
    orders 15-17 (radial at 1245 Hz, axial at 1412 Hz), within 0.1 % (measured 1e-5). The
    engine's Monte Carlo (`method="spectral"`) gives the time solve's levels in every band
    within 1 %."""
    sp = housed_spindle(paper_spindle)
    model = bj.prepare(sp, damping=bj.modal_damping(paper_spindle, 0.02))
    dist = bj.WavinessDistribution(16, inner_radial=bj.OrderLaw((15, 16, 17), "rayleigh", 0.1e-6))
    mc = bj.monte_carlo(model, (dist, None), 2, 3, progress=False)
    assert np.all(mc.success) and mc.spec.levels == "steady" and np.all(mc.table["fallback"] == 0)
    lin = bj.linearise(model)
    lo, hi = 300.0, 1800.0
    for i in range(2):
        res = bj.linear_response(lin, bj.sample_waviness((dist, None), bj.sample_key(3, i)))
        f = np.asarray(res.frequencies)
        inband = (f >= lo) & (f < hi)
        v = 2j * np.pi * f[:, None] * np.asarray(res.housing_q[:, 0])  # housing 0, (lines, 3)
        ms = 0.5 * np.sum(np.abs(v[inband]) ** 2, axis=0)  # (x, y, z) mean squares
        radial, axial = np.sqrt(0.5 * (ms[0] + ms[1])), np.sqrt(ms[2])
        got_r = mc.table["b0.housing_velocity_radial.medium"][i]
        got_a = mc.table["b0.housing_velocity_axial.medium"][i]
        print(f"sample {i}: radial {got_r / radial - 1:+.2e}, axial {got_a / axial - 1:+.2e}")
        assert abs(got_r / radial - 1) < 1e-3, (i, got_r, radial)
        assert abs(got_a / axial - 1) < 1e-3, (i, got_a, axial)
    # Every band above 1e-6 of its channel's strongest: e.g. the radial low bands at 1e-5 of
    # the strongest, where the 20 ms record's own level is 400x the band's (the strong lines'
    # leakage) and the steady levels read the engine's lines corrected by the record's
    # difference from them (the engine's level is a 0.2 s record's to 1e-5).
    spec = bj.monte_carlo(model, (dist, None), 2, 3, method="spectral", progress=False)
    for ch in ("b0.housing_velocity_radial", "b0.housing_velocity_axial", "b1.velocity_radial"):
        keys = [f"{ch}.{band}" for band in ("low", "medium", "high")]
        top = max(np.max(np.asarray(mc.table[k])) for k in keys)
        for key in keys:
            a, b = np.asarray(spec.table[key]), np.asarray(mc.table[key])
            strong = b >= 1e-6 * top
            print(key, b, np.max(np.abs(a - b)[strong] / b[strong], initial=0.0))
            assert np.all(np.abs(a - b)[strong] < 1e-2 * b[strong]), (key, a, b)
