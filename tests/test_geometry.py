"""Geometry validation: invalid input is refused with a message naming field and range."""

import numpy as np
import pytest

import bearingjax as bj

GOOD = dict(
    n_balls=16,
    ball_diameter=22.23,
    pitch_diameter=125.26,
    inner_groove_radius=11.63,
    outer_groove_radius=11.63,
    diametral_clearance=0.43,
)


def make(**kw):
    return bj.BallBearing.from_mm(**{**GOOD, **kw})


def test_paper_geometry_derived_quantities():
    b = make()
    assert abs(np.degrees(float(b.free_contact_angle)) - 37.696) < 1e-3
    assert abs(float(b.curvature_centre_distance) - 1.03e-3) < 1e-12
    assert abs(float(b.ball_mass) - 7850 * np.pi / 6 * 0.02223**3) < 1e-12
    # R_i - R_o = A cos(alpha_0) = A - P_d/2.
    assert (
        abs(
            float(b.inner_groove_centre_radius - b.outer_groove_centre_radius)
            - (1.03e-3 - 0.215e-3)
        )
        < 1e-12
    )


@pytest.mark.parametrize(
    "kw, match",
    [
        (
            dict(ball_diameter=-1.0),
            r"ball_diameter \(m\) = -0.001 is outside the valid range \(0, ",
        ),
        (dict(pitch_diameter=0.0), r"pitch_diameter \(m\) = 0 is outside the valid range"),
        (dict(inner_groove_radius=11.0), r"inner_groove_radius \(m\) = 0.011 .*\(> D/2\)"),
        (dict(outer_groove_radius=11.115), r"outer_groove_radius"),
        (dict(diametral_clearance=-0.1), r"diametral_clearance \(m\) = -0.0001 .*\[0, 0.00206\)"),
        (dict(diametral_clearance=2.1), r"diametral_clearance .*leaves no contact angle"),
        (dict(n_balls=18), r"18 balls of this size do not fit"),
        (dict(n_balls=2), r"n_balls = 2 must be an integer >= 3"),
    ],
)
def test_invalid_geometry_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        make(**kw)


def test_invalid_material_is_refused():
    with pytest.raises(
        ValueError, match=r"poisson_ratio = 0.6 is outside the valid range \(-1, 0.5\)"
    ):
        bj.Material(poisson_ratio=0.6)
    with pytest.raises(ValueError, match=r"youngs_modulus"):
        bj.Material(youngs_modulus=-1.0)


def test_invalid_loads_and_spindles_are_refused(paper_bearing):
    with pytest.raises(
        ValueError, match=r"axial_load \(N\) = -5 is outside the valid range \(0, inf\)"
    ):
        bj.operating_point(paper_bearing, axial_load=-5.0, speed_rpm=1000)
    with pytest.raises(ValueError, match=r"speed_rpm = -1 "):
        bj.operating_point(paper_bearing, axial_load=1e3, speed_rpm=-1)
    rotor = bj.presets.jang_jeong_2004_rotor()
    with pytest.raises(ValueError, match="arrangement must be"):
        bj.Spindle.two_bearing(rotor, paper_bearing, 0.08, 1e4, 1e4, arrangement="sideways")
    with pytest.raises(ValueError, match="bearings: give one or more"):
        bj.Spindle(rotor, (), (), (), 1000.0, 1e4)
    # One bearing is a spindle (the ISO 15242 rig); its thrust carries the preload.
    one = bj.Spindle(rotor, (paper_bearing,), (0.0,), (-1.0,), 1000.0, 1e4)
    assert float(one.thrust) == -1e4
    with pytest.raises(ValueError, match="mass"):
        bj.Rotor(mass=0.0, transverse_inertia=1.0, polar_inertia=1.0)
    bj.Rotor(mass=1.0, transverse_inertia=1.0, polar_inertia=0.0)  # a body that does not spin
    with pytest.raises(ValueError, match=r"polar_inertia \(kg m\^2\) = -1 .* \[0, inf\)"):
        bj.Rotor(mass=1.0, transverse_inertia=1.0, polar_inertia=-1.0)
