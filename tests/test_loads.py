"""External loads on the rotor (bearingjax._loads): the static equilibrium under a radial load,
the unbalance's 1x response against the rotor's frequency response, and the varying-compliance
lines at Z f_c that a radial load makes in a perfect bearing."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj
from bearingjax._montecarlo.summary import settle_time, study_setup
from bearingjax.internal import bearing_loads_at


def _loaded(spindle, *loads):
    return eqx.tree_at(lambda s: s.loads, spindle, tuple(loads))


def test_static_equilibrium_under_a_radial_load(paper_spindle):
    z = paper_spindle.bearings[0].n_balls
    q = {}
    for name, f, station in [
        ("small", (0.0, -10.0, 0.0), 0.0),
        ("down", (0.0, -2000.0, 0.0), 0.0),
        ("rotated", None, 0.0),
        ("heavy", (0.0, -10000.0, 0.0), 0.0),
        ("off-centre", (0.0, -2000.0, 0.0), 0.02),
    ]:
        if f is None:  # 3 ball pitches on: the ball set maps onto itself
            a = 3 * 2 * np.pi / z
            f = (2000.0 * np.sin(a), -2000.0 * np.cos(a), 0.0)
        m = bj.prepare(_loaded(paper_spindle, bj.PointLoad(f, station)))
        ld, ok = bearing_loads_at(m, 0.0, m.static_q, None)
        ld = np.asarray(ld)
        # Force and moment balance with the load (moment r x F about the mass centre).
        total = ld.sum(axis=0) + np.array([f[0], f[1], f[2], -station * f[1], station * f[0]])
        assert np.max(np.abs(total)) < 1e-8 * 2000.0, (name, total)
        q[name] = (np.asarray(m.static_q), ld)
    # A symmetric spindle: each bearing carries half the load at the centre. (Off the centre
    # the lever rule does not hold: the face-to-face pair's pressure lines cross between the
    # bearings at these contact angles, and each bearing carries a moment; the balance above
    # is the check.)
    assert abs(q["down"][1][0, 1] - 1000.0) < 1e-6 and abs(q["down"][1][1, 1] - 1000.0) < 1e-6
    # The rotor moves along the load, by K^-1 F for a small load, and stiffens (Hertz) with more.
    m0 = bj.prepare(paper_spindle)
    lin = np.linalg.solve(np.asarray(m0.stiffness), np.array([0.0, -10.0, 0, 0, 0]))
    assert q["small"][0][1] == pytest.approx(float(lin[1]), rel=1e-3)
    assert abs(q["down"][0][0]) < 1e-9 * abs(q["down"][0][1])
    k_down, k_heavy = 2000.0 / -q["down"][0][1], 10000.0 / -q["heavy"][0][1]
    assert k_heavy > 1.2 * k_down
    # Rotating the load by 3 ball pitches rotates the displacement by as much.
    a = 3 * 2 * np.pi / z
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    assert np.allclose(q["rotated"][0][:2], rot @ q["down"][0][:2], rtol=0, atol=1e-9 * 15e-6)


def test_loads_are_checked_and_refused_where_they_do_not_apply(paper_spindle):
    with pytest.raises(ValueError, match="PointLoad.force"):
        bj.PointLoad((1.0, 2.0))
    with pytest.raises(ValueError, match="mass_eccentricity"):
        bj.Unbalance(-1e-5)
    with pytest.raises(ValueError, match="loads\\[0\\]"):
        bj.Spindle.two_bearing(
            paper_spindle.rotor, paper_spindle.bearings[0], 0.08, 10e3, 10_000, loads=("500 N",)
        )
    g = bj.gravity(paper_spindle.rotor)
    assert np.allclose(np.asarray(g.force), [0.0, -float(paper_spindle.rotor.mass) * 9.80665, 0])
    loaded = _loaded(paper_spindle, g)
    lm = bj.prepare(loaded, damping=bj.modal_damping(loaded, 0.02))
    with pytest.raises(ValueError, match="spindle.loads"):
        bj.linearise(lm)
    # The Monte Carlo's steady-state levels need the engine: it says so and reads each record
    # after the settle time (started from the static equilibrium under the loads).
    d = (bj.WavinessDistribution(16, oversize_std=1e-7), None)
    with pytest.warns(UserWarning, match="spectral engine, which does not apply"):
        chunk_model, spec = study_setup(
            lm, None, d, "time", "steady", None, None, 20_000.0, None, "hann", None
        )
    assert chunk_model is lm and spec.levels == "record"
    assert spec.transient == spec.settle == pytest.approx(settle_time(lm)) and spec.settle > 0
    # A load the preload cannot carry unloads balls: a code, or an error that names it.
    heavy = _loaded(paper_spindle, bj.PointLoad((0.0, -2e5, 0.0)))
    assert bj.code_names(bj.prepare(heavy, throw=False).result).item() == "contact_lost"
    with pytest.raises(bj.SolverError, match="contact"):
        bj.prepare(heavy)


@pytest.mark.slow
def test_unbalance_gives_the_rotor_frequency_response(paper_spindle):
    """No waviness, an unbalance at +20 mm: the 1x steady response of the time solve is
    `H(Omega) F` of the rotor's matrices, `F = m e Omega^2 e^{i phase} (1, -i, 0, i z, z)`."""
    damping = bj.modal_damping(paper_spindle, 0.02)
    me, zs, phase = 2e-5, 0.02, 0.3
    model = bj.prepare(_loaded(paper_spindle, bj.Unbalance(me, zs, phase)), damping=damping)
    w = float(paper_spindle.speed)
    revs = 10
    fs = 40 * w / (2 * np.pi)
    res = bj.simulate(model, None, duration=revs * 2 * np.pi / w, transient=0.1, sample_rate=fs)
    assert res.success
    t = np.asarray(res.ts)
    q = np.asarray(res.q)
    # Exact projection on e^{i w t} over whole revolutions.
    e = np.exp(-1j * w * t)
    amp = 2 * (q * e[:, None]).mean(axis=0)
    k, c, g = (np.asarray(x) for x in (model.stiffness, model.damping, model.gyro))
    mm = np.asarray(paper_spindle.rotor.mass_matrix)
    f = me * w**2 * np.exp(1j * phase) * np.array([1, -1j, 0, 1j * zs, zs])
    want = np.linalg.solve(k - w**2 * mm + 1j * w * (c + g), f)
    big = np.max(np.abs(want))
    assert np.max(np.abs(amp - want)) < 1e-4 * big, (amp, want)  # measured 2.8e-6
    # Phase convention: at t = 0 the force points along +x rotated by `phase`.
    f0 = np.asarray(bj.Unbalance(me, zs, phase).generalised(w, 0.0))
    assert np.allclose(f0[:2], me * w**2 * np.array([np.cos(phase), np.sin(phase)]))


@pytest.mark.slow
def test_radial_load_makes_the_varying_compliance_lines(paper_spindle):
    """A perfect bearing under a radial load: the ball loads turn with the cage, and the
    bearing forces carry lines at multiples of Z f_c only (the response is periodic in a ball
    pitch). With every ball loaded the line is small and grows steeply with the load (the
    Z-th Fourier harmonic of the ball loads round the bearing); none without a load."""
    z = paper_spindle.bearings[0].n_balls
    fc = float(bj.spindle_operating_point(paper_spindle)[0].cage_frequency)
    damping = bj.modal_damping(paper_spindle, 0.02)
    line, off = {}, {}
    for f in (5000.0, 15000.0):
        model = bj.prepare(_loaded(paper_spindle, bj.PointLoad((0.0, -f, 0.0))), damping=damping)
        res = bj.simulate(model, None, duration=2 / fc, transient=0.05, sample_rate=8 * z * fc)
        assert res.success and float(jnp.min(res.min_contact_load)) > 0
        t = np.asarray(res.ts)
        fy = np.asarray(res.loads[:, 0, 1])
        assert np.mean(fy) == pytest.approx(0.5 * f, rel=1e-2)  # the static share
        proj = lambda n: 2 * abs(np.mean(fy * np.exp(-2j * np.pi * n * fc * t)))  # noqa: E731
        line[f] = proj(z)
        off[f] = max(proj(n) for n in (1, 2, z // 2, z - 1, z + 1))
    # Measured: 1.5e-6 N at 5 kN, 4.5e-3 N at 15 kN (and 2e-8 N, the solve's floor, at 2 kN).
    assert line[15000.0] > 3.0**4 * line[5000.0], line
    assert line[15000.0] > 1e-7 * 15000.0, line
    assert off[15000.0] < 1e-2 * line[15000.0], (off, line)


def test_natural_frequencies_about_the_loaded_equilibrium(paper_spindle):
    """The modes of a radially loaded spindle are about its static equilibrium: Hertz
    stiffening raises every frequency, the radial pair splits along and across the load,
    and the frequencies equal those of the numpy reference's stiffness (complex step about
    its own static equilibrium, averaged over the same 8 cage angles of one ball pitch)."""
    from bearingjax import _reference
    from bearingjax._rotor import _modes_from_matrices

    free = {m.name: m.frequency for m in bj.natural_frequencies(paper_spindle)}
    light = bj.natural_frequencies(_loaded(paper_spindle, bj.PointLoad((0.0, -10.0, 0.0))))
    for m in light:  # 10 N: the radial pair splits by 1e-5 and nothing else moves
        assert m.frequency == pytest.approx(free[m.kind if m.kind != "rocking" else m.name], 1e-5)
    spl = _loaded(paper_spindle, bj.PointLoad((0.0, -15e3, 0.0)))
    modes = bj.natural_frequencies(spl)
    assert 0 < modes.stiffness_variation < 1e-3  # measured 5.9e-5 at 15 kN
    radial = [m for m in modes if m.kind == "radial"]
    assert len(radial) == 2 and all(m.whirl == "" for m in radial)  # straight orbits
    across, along = radial  # ascending: the stiffer one moves along the load (y)
    assert abs(along.shape[1]) > 10 * abs(along.shape[0])
    assert abs(across.shape[0]) > 10 * abs(across.shape[1])
    assert across.frequency > 1.3 * free["radial"]  # measured 2735 Hz against 1989 Hz
    for name in ("backward rocking", "forward rocking", "axial"):
        got = next(m.frequency for m in modes if m.name == name)
        assert got > 1.05 * free[name], name
    ref = _reference.ReferenceRotor(spl)
    q = ref.static_equilibrium()
    assert np.max(np.abs(q - modes.static_q)) < 1e-9 * np.max(np.abs(q))
    z, wc, ks = spl.bearings[0].n_balls, ref.cage_speeds[0], []
    for j in range(8):
        t, k = 2 * np.pi * j / (8 * z) / wc, np.zeros((5, 5))
        for i in range(5):
            dq = q.astype(complex)
            dq[i] += 1e-30j
            k[:, i] = -ref.loads(t, dq, waviness=False, steps=None)[0].sum(axis=0).imag / 1e-30
        ks.append(k)
    rot = spl.rotor
    expect = _modes_from_matrices(
        rot.mass_matrix, rot.gyroscopic_matrix(spl.speed), np.mean(ks, axis=0), spl.speed, 0.04
    )
    assert [m.name for m in expect] == [m.name for m in modes]
    for a, b in zip(expect, modes):
        assert b.frequency == pytest.approx(a.frequency, rel=1e-9)
    with pytest.raises(ValueError, match="offsets cannot be given"):
        bj.natural_frequencies(spl, offsets=[1e-5, 1e-5])
