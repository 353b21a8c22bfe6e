"""Eq 10's signs: race waviness (p, q) moves each groove-curvature centre along local +r/+z, so
the groove-centre distance changes by p_i - p_o and q_i - q_o (pinned on the geometry, on the
bearing load, and on a spectrum with radial and axial outer waviness of one order together)."""

import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax._bearing import ContactPerturbation

EPS = 1e-7


@pytest.mark.parametrize("sign", [1.0, -1.0])
@pytest.mark.parametrize("rotating", ["inner", "outer"])
@pytest.mark.parametrize(
    "component, d_r, d_z",
    [
        ("inner_radial", 1, 0),
        ("outer_radial", -1, 0),
        ("inner_axial", 0, 1),
        ("outer_axial", 0, -1),
    ],
)
def test_groove_centre_distance_follows_eq10(paper_bearing, component, d_r, d_z, sign, rotating):
    c, s = jnp.cos(jnp.arange(4.0)), jnp.sin(jnp.arange(4.0))
    base = bji.ball_inputs(paper_bearing, jnp.zeros(5), c, s, 0.04, sign, 1e-5, rotating=rotating)
    pert = ContactPerturbation(**{component: jnp.full(4, EPS)})
    moved = bji.ball_inputs(paper_bearing, jnp.zeros(5), c, s, 0.04, sign, 1e-5, pert, rotating)
    np.testing.assert_allclose(moved.delta_r - base.delta_r, d_r * EPS, rtol=1e-9, atol=1e-18)
    np.testing.assert_allclose(moved.delta_z - base.delta_z, d_z * EPS, rtol=1e-9, atol=1e-18)


@pytest.mark.slow
def test_outer_waviness_relieves_the_balls(paper_spindle):
    """Positive outer waviness (radial or axial, every ball) lowers the bearing's axial load, and
    positive inner waviness raises it: the load changes of radial and axial waviness of one race
    have the same sign."""
    offsets = paper_spindle.axial_offsets()
    z = paper_spindle.bearings[0].n_balls
    base = bj.bearing_loads(paper_spindle, jnp.zeros(5), offsets)[0][0, 2]

    def load(component):
        pert = ContactPerturbation(**{component: jnp.full(z, EPS)})
        loads = bj.bearing_loads(paper_spindle, jnp.zeros(5), offsets, perturbations=(pert, None))
        return float(jnp.abs(loads[0][0, 2]) - jnp.abs(base))

    changes = {c: load(c) for c in ("inner_radial", "inner_axial", "outer_radial", "outer_axial")}
    assert changes["inner_radial"] > 0 and changes["inner_axial"] > 0, changes
    assert changes["outer_radial"] < 0 and changes["outer_axial"] < 0, changes


@pytest.mark.slow
def test_outer_radial_and_axial_waviness_add_up_on_the_axial_line(paper_spindle):
    """Outer race l = 16 = Z, radial and axial together with equal phases: both move every
    ball's load in step, so the Z f_c axial line of the pair is the sum of the two alone (the
    wrong sign of q_o makes it their difference, about 50 % off)."""
    model = bj.prepare(paper_spindle)
    z = 16

    def line(radial, axial):
        w = bj.Waviness(
            z,
            outer_radial=bj.RaceWaviness.single(16, radial),
            outer_axial=bj.RaceWaviness.single(16, axial),
        )
        res = bj.simulate(model, (w, None), duration=0.02, transient=0.01, sample_rate=20_000)
        spec = bj.amplitude_spectrum(res.axial_force(0), float(res.dt), window="flattop")
        f_line = 16 * float(model.bearings[0].cage_speed) / (2 * np.pi)
        return spec.amplitude_at(f_line, bins=2)

    a_r, a_a, a_both = line(1e-7, 0.0), line(0.0, 1e-7), line(1e-7, 1e-7)
    assert a_r > 0 and a_a > 0
    np.testing.assert_allclose(a_both, a_r + a_a, rtol=0.03)
