"""Race control: the paper's outer-race control (Eq 20) and inner-race control beside it.

Checked from the kinematics, not from the formulas the library uses: at every ball the
velocities of the ball and of each race at the contact point agree in the rolling direction
(no slip), and the ball does not spin about the normal of the controlling contact relative
to that race (the definition of race control), while it does at the other. Then Harris's
formulas in Harris's notation (Harris & Kotzalas, *Advanced Concepts of Bearing Technology*,
ch. 2: `tan(beta)`, `omega_m`, `omega_R`) fed the solved contact angles, the classical
low-speed limits, the statics unchanged at rest, Jones's criterion, and the refusal where
the hypothesis cannot hold. The numpy reference agrees with the time solve's right-hand side
under inner-race control in tests/test_reference.py.
"""

import dataclasses

import numpy as np
import pytest

import bearingjax as bj


@pytest.fixture(scope="module")
def points():
    """The paper's bearing at 10 kN and 10000 rpm under both hypotheses, and at rest."""
    out = {}
    for rc in ("outer", "inner"):
        b = bj.presets.jang_jeong_2004_bearing(race_control=rc)
        out[rc] = bj.operating_point(b, 10e3, 10_000.0)
        out[rc, "rest"] = bj.operating_point(b, 10e3, 0.0)
        out[rc, "slow"] = bj.operating_point(b, 10e3, 1.0)
    return out


def _kinematics(op):
    """Rolling slip at both contacts and spin about each contact normal relative to its race
    (rad/s), from the ball's angular velocity `omega_c e_z + omega_b a`, spin axis
    `a = (-sin zeta, cos zeta)` in the local (r, z) plane, ball centre on the operating pitch
    circle moving at `omega_c d_m / 2`; outer contact point `C + D/2 n_o`, inner `C - D/2 n_i`
    (the inner groove centre lies beyond the ball centre)."""
    b = op.balls
    d = float(op.bearing.ball_diameter)
    dm, wc, wb = (np.asarray(x).ravel()[0] for x in (b.pitch_diameter, b.cage_speed, b.ball_speed))
    cz, sz = (np.asarray(x).ravel()[0] for x in (b.cos_zeta, b.sin_zeta))
    w_r, w_z = -wb * sz, wb * cz + wc  # ball angular velocity, stationary frame (r, z)
    wi, wo = float(op.speed), 0.0
    out = {}
    for name, (c, s), side, w_race in (
        ("outer", (b.cos_outer, b.sin_outer), 1.0, wo),
        ("inner", (b.cos_inner, b.sin_inner), -1.0, wi),
    ):
        c, s = np.asarray(c).ravel()[0], np.asarray(s).ravel()[0]
        radius = 0.5 * dm + side * 0.5 * d * c  # of the contact point
        # tangential velocity of the ball's material there: v_C + (Omega x side D/2 n)_t
        v_ball = wc * 0.5 * dm + side * 0.5 * d * (w_z * c - w_r * s)
        out[name + "_slip"] = (v_ball - w_race * radius) / (wi * 0.5 * dm)
        out[name + "_spin"] = (w_r * c + (w_z - w_race) * s) / wi
    return out


@pytest.mark.parametrize("rc", ["outer", "inner"])
def test_rolling_without_slip_and_no_spin_at_the_controlling_contact(points, rc):
    k = _kinematics(points[rc])
    assert abs(k["outer_slip"]) < 1e-12 and abs(k["inner_slip"]) < 1e-12, k
    other = "inner" if rc == "outer" else "outer"
    assert abs(k[rc + "_spin"]) < 1e-12, k
    assert abs(k[other + "_spin"]) > 0.05, k  # the ball spins at the other contact


@pytest.mark.parametrize("rc", ["outer", "inner"])
def test_harris_formulas_at_the_solved_contact_angles(points, rc):
    op = points[rc]
    b = op.balls
    one = lambda x: float(np.asarray(x).ravel()[0])  # noqa: E731
    ai, ao = one(b.inner_contact_angle), one(b.outer_contact_angle)
    g = float(op.bearing.ball_diameter) / one(b.pitch_diameter)  # gamma' = D / d_m
    if rc == "outer":
        tan_b = np.sin(ao) / (np.cos(ao) + g)
    else:
        tan_b = np.sin(ai) / (np.cos(ai) - g)
    beta = np.arctan(tan_b)
    assert one(b.zeta) == pytest.approx(beta, rel=1e-12)
    wi = float(op.speed)
    ko = (np.cos(ao) + tan_b * np.sin(ao)) / (1 + g * np.cos(ao))
    ki = (np.cos(ai) + tan_b * np.sin(ai)) / (1 - g * np.cos(ai))
    w_m = wi * ki**-1 / (ko**-1 + ki**-1)  # Harris's omega_m, outer ring fixed
    w_r = -wi / (g * np.cos(beta) * (ko + ki))  # Harris's omega_R
    assert 2 * np.pi * float(op.cage_frequency) == pytest.approx(w_m, rel=1e-12)
    assert one(b.ball_speed) == pytest.approx(w_r, rel=1e-12)


def test_the_hypotheses_at_rest_low_speed_and_speed(points):
    bearing = points["outer"].bearing
    gamma = float(bearing.ball_diameter / bearing.pitch_diameter)
    f = 1.0 / 60.0
    for rc in ("outer", "inner"):
        # At rest there is no gyroscopic moment: the statics do not depend on the hypothesis.
        rest, ref = points[rc, "rest"], points["outer", "rest"]
        for name in ("inner_contact_angle", "outer_contact_angle", "inner_force", "outer_force"):
            assert np.allclose(getattr(rest.balls, name), getattr(ref.balls, name), rtol=1e-12)
        # At 1 rpm: the classical cage frequency for both, and the roll speed of the spin
        # axis each one sets, f (d_m / 2D)(1 - gamma^2 cos^2 alpha) / cos(alpha - beta).
        slow = points[rc, "slow"]
        alpha = float(slow.inner_contact_angle)
        cg = gamma * np.cos(alpha)
        assert float(slow.cage_frequency) == pytest.approx(0.5 * f * (1 - cg), rel=1e-4)
        beta = float(np.mean(slow.balls.zeta))
        fb = f / (2 * gamma) * (1 - cg**2) / np.cos(alpha - beta)
        assert float(slow.ball_spin_frequency) == pytest.approx(fb, rel=1e-4)
        assert float(slow.axial_load) == pytest.approx(10e3, rel=1e-10)
        assert float(points[rc].axial_load) == pytest.approx(10e3, rel=1e-10)
    # At 10000 rpm the friction moves to the inner contact: measured f_c 78.43 Hz (outer)
    # against 70.52 Hz (inner), alpha_i 50.6 against 43.0 deg, zeta 19.5 against 50.9 deg.
    out, inn = points["outer"], points["inner"]
    assert float(inn.cage_frequency) < 0.95 * float(out.cage_frequency)
    assert float(inn.inner_contact_angle) < float(out.inner_contact_angle) - np.radians(5)
    # Jones: at the paper's point the outer contact holds the ball (ratio > 1), the paper's
    # choice; inner-race control there asks a traction of ~0.3 of the inner contact, beyond
    # what a lubricated contact carries.
    assert float(out.jones_ratio) > 1.5
    assert 0.95 < float(points["outer", "slow"].jones_ratio) < 1.05
    assert float(out.traction) < 0.1 < float(inn.traction)


def test_contact_ellipse_of_a_circular_contact():
    # Equal curvatures in both planes: kappa = 1, a* = 1, E = pi/2.
    from bearingjax._hertz import contact_ellipse_factor

    a_star, e = contact_ellipse_factor(100.0, 100.0, -20.0, -20.0)
    assert float(a_star) == pytest.approx(1.0, rel=1e-8)  # kappa >= 1 + 1e-9 (its bracket)
    assert float(e) == pytest.approx(np.pi / 2, rel=1e-8)


def test_inner_race_control_that_cannot_hold_is_refused():
    b = bj.presets.jang_jeong_2004_bearing(race_control="inner")
    # At 25000 rpm the friction 2 M_G / D would carry more than the 10 kN preload.
    op = bj.operating_point(b, 10e3, 25_000.0, throw=False)
    assert op.result == bj.RESULTS.race_control_not_carried
    with pytest.raises(bj.SolverError, match="inner-race control"):
        bj.operating_point(b, 10e3, 25_000.0)
    # The paper's hypothesis carries it.
    assert bj.operating_point(dataclasses.replace(b, race_control="outer"), 10e3, 25_000.0).success


def test_race_control_is_validated_and_read_from_study_files(tmp_path):
    with pytest.raises(ValueError, match="race_control must be 'outer'"):
        bj.presets.jang_jeong_2004_bearing(race_control="cage")
    sp = bj.presets.jang_jeong_2004(race_control="inner")
    path = tmp_path / "s.toml"
    path.write_text(bj.to_toml(sp))
    back = bj.load_config(path)
    assert [b.race_control for b in back.spindle.bearings] == ["inner", "inner"]
    text = path.read_text().replace('race_control = "inner"', 'race_control = "cage"', 1)
    path.write_text(text)
    with pytest.raises(bj.ConfigError, match="race_control: 'cage' is not one of outer, inner"):
        bj.load_config(path)
