"""External loads on the rotor (bearingjax._loads): the static equilibrium under a radial load,
the unbalance's 1x response against the rotor's frequency response, and the varying-compliance
lines at Z f_c that a radial load makes in a perfect bearing."""

import dataclasses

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
    # A load the preload cannot carry unloads balls: a code, or an error that names it (and
    # the way out). (On the 10 kN preload even 200 kN keeps every ball loaded: reached by
    # continuation in the load, 809 N the least ball load, 33 kN the largest.)
    heavy = dataclasses.replace(
        _loaded(paper_spindle, bj.PointLoad((0.0, -5e3, 0.0))), preload=200.0
    )
    assert bj.code_names(bj.prepare(heavy, throw=False).result).item() == "contact_lost"
    with pytest.raises(bj.SolverError, match="contact_loss='allow'"):  # the way out
        bj.prepare(heavy)
    with pytest.raises(ValueError, match="contact_loss must be one of"):
        bj.presets.jang_jeong_2004(contact_loss="ignore")
    with pytest.raises(ValueError, match="'static'"):
        bj.spindle_operating_point(paper_spindle, q="loaded")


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


def test_stribeck_load_zone_with_unloaded_balls():
    """Stribeck's load distribution: a radial load on a bearing at zero clearance (a 1 N
    preload only closes the contacts) at rest unloads the balls outside a 180 deg load zone
    (`contact_loss="allow"`), the ball loads follow `Q_max cos(psi)^1.5` and
    `Q_max = F_r / (Z J_r cos(alpha))` with the load-zone integral `J_r(0.5)`: 4.37 F_r /
    (Z cos alpha) for many balls (Harris & Kotzalas, *Essential Concepts*, ch. 7), and
    `Z / sum cos(psi_j)^2.5` over the loaded balls for 16 of them (4.368 with a ball on the
    load line)."""
    f = 4000.0  # N at the centre: 2 kN a bearing
    load = (bj.PointLoad((0.0, -f, 0.0)),)
    sp = bj.presets.jang_jeong_2004(preload=1.0, speed_rpm=0.0, loads=load, contact_loss="allow")
    ops = bj.spindle_operating_point(sp, q="static")
    for op in ops:
        z = op.bearing.n_balls
        q = np.asarray(op.balls.inner_force)
        psi = np.asarray(op.azimuth)
        c = np.cos(psi - 1.5 * np.pi)  # the load points along -y, psi = 270 deg
        j = int(np.argmax(q))
        assert psi[j] == pytest.approx(1.5 * np.pi)
        cos_a = float(np.cos(op.balls.inner_contact_angle[j]))
        ratio = float(op.max_ball_load) * z * cos_a / (0.5 * f)
        discrete = z / np.sum(np.clip(c, 0.0, None) ** 2.5)
        assert discrete == pytest.approx(4.368, abs=1e-3)
        assert ratio == pytest.approx(discrete, rel=2e-3), ratio  # measured 4.3714
        assert ratio == pytest.approx(4.37, rel=3e-3)
        # The load zone: the balls with cos(psi) < 0 are unloaded; those at +-90 deg carry
        # only the preload's share (0.1 N), the others Q_max cos^1.5 (to 1e-3 of Q_max:
        # the contact angle varies round the bearing).
        assert list(np.asarray(op.unloaded)) == list(c < -1e-9)
        assert np.all(q[c < -1e-9] == 0.0)
        assert np.max(np.abs(q / q[j] - np.clip(c, 0.0, None) ** 1.5)) < 1e-3
        s = op.summary()
        assert s["unloaded_balls"] == 7 and s["max_ball_load_n"] == pytest.approx(q[j])
        assert s["min_ball_load_n"] == 0.0 and np.isfinite(s["jones_ratio"])
    # By default the same point is refused (`test_loads_are_checked_and_refused...`).


@pytest.mark.slow
def test_load_zone_with_radial_clearance():
    """Stribeck with clearance: two 6304-size deep-groove bearings in tandem whose 1 N axial
    load is a thrust (the rings float axially and centre, so the 12 um diametral clearance
    `P_d` is radial play), a radial load at rest. Harris's load distribution (*Essential
    Concepts*, ch. 7): a ball at `psi` is compressed by `delta_r cos(psi - psi_0) - P_d / 2`
    and carries `Q ~ delta^1.5`, with `(delta_r, psi_0)` the inner ring's radial displacement
    (the static `q`); the load zone shrinks below 180 deg (`epsilon < 1/2`), and
    `Q_max Z cos(alpha) / F_r` rises above the zero-clearance 4.37 toward the "5 with a
    typical clearance" of the rule of thumb, back toward 4.37 as the load grows."""
    b = bj.presets.bearing_6304()
    pd = float(b.diametral_clearance)
    ratios, eps = [], []
    for fr in (1000.0, 4000.0):
        sp = bj.Spindle(
            rotor=bj.Rotor(0.5, 1e-3, 1e-4),
            bearings=(b, b),
            positions=(-0.02, 0.02),
            contact_signs=(1.0, 1.0),
            speed=0.0,
            preload=1.0,
            loads=(bj.PointLoad((0.0, -fr, 0.0)),),
            contact_loss="allow",
        )
        q = np.asarray(bj.prepare(sp).static_q)
        assert abs(q[2]) > 5 * pd  # the float: the rings centre axially (76 um here)
        for zk, op in zip(sp.positions, bj.spindle_operating_point(sp, q="static")):
            dx, dy = q[0] + zk * q[4], q[1] - zk * q[3]  # the inner ring at the bearing
            dr, psi0 = np.hypot(dx, dy), np.arctan2(dy, dx)
            force = np.asarray(op.balls.inner_force)
            d = dr * np.cos(np.asarray(op.azimuth) - psi0) - pd / 2
            want = np.clip(d, 0.0, None) ** 1.5 / d.max() ** 1.5
            assert np.max(np.abs(force / force.max() - want)) < 1e-4  # measured 4e-5, 7e-7
            assert np.sum(d > 0) < b.n_balls / 2  # a load zone under 180 deg
            j = int(np.argmax(force))
            cos_a = float(np.cos(op.balls.inner_contact_angle[j]))
            ratios.append(force[j] * b.n_balls * cos_a / (fr / 2))
            eps.append(0.5 * (1.0 - pd / (2 * dr)))
    assert 4.8 < ratios[0] < 5.2 and 0.3 < eps[0] < 0.36  # measured 4.97 at epsilon 0.33
    assert 4.37 < ratios[2] < ratios[0] and eps[0] < eps[2] < 0.5  # 4.50 at 0.41


def test_unloaded_balls_at_speed_match_the_reference():
    """A radial load 25x the preload at 10000 rpm: 7 balls of each bearing lose the inner
    contact (held on the outer race by the centrifugal force); the static equilibrium
    (continued in the load: the first-order guess is far off) and the ball loads equal the
    numpy reference's, solved independently, to round-off."""
    from bearingjax import _reference

    load = (bj.PointLoad((0.0, -5000.0, 0.0)),)
    sp = bj.presets.jang_jeong_2004(preload=200.0, loads=load, contact_loss="allow")
    model = bj.prepare(sp)
    op = bj.spindle_operating_point(sp, q="static")[0]
    assert int(np.sum(np.asarray(op.unloaded))) == 7
    assert float(jnp.min(op.balls.outer_force)) > 0  # the centrifugal force holds them
    ref = _reference.ReferenceRotor(sp)
    q_ref = ref.static_equilibrium()
    q = np.asarray(model.static_q)
    assert np.max(np.abs(q - q_ref)) < 1e-9 * abs(q_ref[1]), (q, q_ref)
    _, _, parts, ok, _, _ = ref.balls(0.0, q_ref, waviness=False, steps=None)
    assert ok
    f_ref = parts["f_i"][: op.bearing.n_balls]
    assert np.max(np.abs(np.asarray(op.balls.inner_force) - f_ref)) < 1e-8 * np.max(f_ref)
    assert np.all(f_ref[np.asarray(op.unloaded)] == 0.0)


def test_contact_loss_and_loads_round_trip_through_study_files(tmp_path):
    load = (bj.PointLoad((0.0, -5000.0, 0.0), 0.01), bj.Unbalance(2e-5, 0.02, 0.3))
    sp = bj.presets.jang_jeong_2004(preload=200.0, loads=load, contact_loss="allow")
    path = tmp_path / "s.toml"
    path.write_text(bj.to_toml(sp))
    back = bj.load_config(path).spindle
    assert back.contact_loss == "allow" and len(back.loads) == 2
    assert np.allclose(np.asarray(back.loads[0].force), [0.0, -5000.0, 0.0])
    assert float(back.loads[1].phase) == pytest.approx(0.3)
    path.write_text(path.read_text().replace('contact_loss = "allow"', 'contact_loss = "skip"'))
    with pytest.raises(bj.ConfigError, match="contact_loss: 'skip' is not one of refuse, allow"):
        bj.load_config(path)


@pytest.mark.slow
def test_simulate_with_unloaded_balls_makes_strong_varying_compliance_lines():
    """`simulate` with balls leaving and entering the load zone (`contact_loss="allow"`,
    5 kN on a 200 N preload at 10000 rpm, no waviness): it succeeds, reports the lost
    contacts (`min_contact_load` 0), carries the load on average, and the bearing force
    holds lines at multiples of Z f_c only, far stronger than with every ball loaded
    (`test_radial_load_makes_the_varying_compliance_lines`: 4.5e-3 N at 15 kN)."""
    f = 5000.0
    sp = bj.presets.jang_jeong_2004(
        preload=200.0, loads=(bj.PointLoad((0.0, -f, 0.0)),), contact_loss="allow"
    )
    z = sp.bearings[0].n_balls
    fc = float(bj.spindle_operating_point(sp)[0].cage_frequency)
    model = bj.prepare(sp, damping=bj.modal_damping(sp, 0.02))
    res = bj.simulate(model, None, duration=4 / fc, transient=0.02, sample_rate=8 * z * fc)
    assert res.success and np.all(np.asarray(res.min_contact_load) == 0.0)
    t = np.asarray(res.ts)
    fy = np.asarray(res.loads[:, 0, 1])
    assert np.mean(fy) == pytest.approx(0.5 * f, rel=1e-3)
    proj = lambda n: 2 * abs(np.mean(fy * np.exp(-2j * np.pi * n * fc * t)))  # noqa: E731
    line = proj(z)
    off = max(proj(n) for n in (1, 2, z // 2, z - 1, z + 1))
    assert line > 1e-5 * f, line
    assert off < 1e-2 * line, (off, line)
