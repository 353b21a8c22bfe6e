"""Ball equilibrium and operating points against the paper (Table 6) and closed forms."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel, central_difference

import bearingjax as bj
import bearingjax.internal as bji

RPM = 10_000.0
W = RPM * 2 * np.pi / 60

# Table 6 of the paper (Hz): prior model [3], proposed without F_c/M_G, proposed with.
TABLE6 = bj.presets.JANG_JEONG_2004_TABLE6
# "inner l=15" without F_c/M_G reads 1650.47: a typo for 1350.47 (= 1517.15 - 166.67).
TYPO_ROWS_WITHOUT = {"inner l=15 (radial)"}


@pytest.fixture(scope="module")
def op_with(paper_bearing):
    return bj.operating_point(paper_bearing, 10e3, RPM)


@pytest.fixture(scope="module")
def op_without(paper_bearing):
    return bj.operating_point(paper_bearing, 10e3, RPM, centrifugal=False, gyroscopic=False)


def _prior_rows(bearing):
    c = bj.classic_frequencies(bearing, RPM)
    f, fc, fb, z = c["shaft"], c["cage"], c["ball_spin"], bearing.n_balls
    return {
        "cage f_c": fc,
        "ball spin f_b": fb,
        "outer l=15 (radial)": z * fc,
        "outer l=16 (axial)": z * fc,
        "outer l=17 (radial)": z * fc,
        "inner l=15 (radial)": z * (f - fc) - f,
        "inner l=16 (axial)": z * (f - fc),
        "inner l=17 (radial)": z * (f - fc) + f,
        "ball l=2, 2f_b - f_c (radial)": 2 * fb - fc,
        "ball l=2, 2f_b (axial)": 2 * fb,
        "ball l=2, 2f_b + f_c (radial)": 2 * fb + fc,
    }


@pytest.mark.parametrize("row", list(TABLE6))
def test_table6_prior_column(paper_bearing, row):
    assert_rel(_prior_rows(paper_bearing)[row], TABLE6[row][0], 5e-4, row)


@pytest.mark.parametrize("row", [r for r in TABLE6 if r not in TYPO_ROWS_WITHOUT])
def test_table6_without_centrifugal_gyroscopic(op_without, row):
    assert_rel(bj.table6_lines(op_without)[row], TABLE6[row][1], 5e-3, row)


def test_table6_typo_row_is_the_expected_typo(op_without):
    # Ours matches the corrected value 1350.47 and not the printed 1650.47.
    assert_rel(bj.table6_lines(op_without)["inner l=15 (radial)"], 1350.47, 5e-3, "inner l=15")


@pytest.mark.parametrize("row, tol", [("cage f_c", 0.03), ("ball spin f_b", 0.04)])
def test_table6_with_centrifugal_gyroscopic(op_with, row, tol):
    assert_rel(bj.table6_lines(op_with)[row], TABLE6[row][2], tol, row)


def test_centrifugal_gyroscopic_shift_directions(op_with, op_without):
    # Section 3.2: F_c and M_G raise alpha_i, lower alpha_o and zeta, raise f_c and f_b.
    assert op_with.inner_contact_angle > op_without.inner_contact_angle + np.radians(5)
    assert op_with.outer_contact_angle < op_without.outer_contact_angle - np.radians(5)
    assert np.mean(op_with.balls.zeta) < np.mean(op_without.balls.zeta)
    assert op_with.cage_frequency > op_without.cage_frequency
    assert op_with.ball_spin_frequency > op_without.ball_spin_frequency
    # The axial load is carried at the operating point in both cases.
    assert_rel(op_with.axial_load, 10e3, 1e-9, "axial load")
    assert_rel(op_without.axial_load, 10e3, 1e-9, "axial load")


def test_equal_contact_angles_without_centrifugal_and_gyroscopic(op_without):
    b = op_without.balls
    np.testing.assert_allclose(b.inner_contact_angle, b.outer_contact_angle, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.inner_force, b.outer_force * 0 + b.inner_force, rtol=1e-12)
    # Without F_c the inner and outer loads balance: f_i = f_o.
    np.testing.assert_allclose(b.inner_force, b.outer_force, rtol=1e-9)


def test_contact_angles_vs_speed(paper_bearing):
    speeds = [0.0, 3000.0, 6000.0, 10000.0, 14000.0]
    ai = [float(bj.operating_point(paper_bearing, 10e3, n).inner_contact_angle) for n in speeds]
    ao = [float(bj.operating_point(paper_bearing, 10e3, n).outer_contact_angle) for n in speeds]
    assert np.all(np.diff(ai) > 0), ai
    assert np.all(np.diff(ao) < 0), ao
    assert abs(ai[0] - ao[0]) < 1e-12  # at rest they coincide


def test_low_speed_cage_frequency_limit(paper_bearing):
    # At low speed F_c, M_G vanish and f_c = f (1 - D cos(alpha)/d_m)/2 at the loaded angle.
    op = bj.operating_point(paper_bearing, 10e3, 60.0)
    a = float(op.inner_contact_angle)
    dm = float(np.mean(op.balls.pitch_diameter))
    expected = 0.5 * 1.0 * (1 - float(paper_bearing.ball_diameter) * np.cos(a) / dm)
    assert_rel(op.cage_frequency, expected, 1e-6, "f_c low speed")
    # and the classic ball spin frequency up to the cos(alpha - zeta) of Eq 17
    zeta = float(np.mean(op.balls.zeta))
    g = float(paper_bearing.ball_diameter) * np.cos(a) / dm
    fb = 0.5 * dm / float(paper_bearing.ball_diameter) * (1 - g * g) / np.cos(a - zeta)
    assert_rel(op.ball_spin_frequency, fb, 1e-6, "f_b low speed")


@pytest.mark.slow  # compiles optimistix root_find (26 s)
def test_hand_newton_matches_optimistix(paper_bearing):
    ctx = bji.context_from_bearing(paper_bearing, W, 0.0)
    rng = np.random.default_rng(0)
    q = jnp.asarray(rng.normal(size=5) * np.array([5e-6, 5e-6, 5e-6, 3e-5, 3e-5]))
    psi = jnp.arange(16.0) * (2 * np.pi / 16)
    c, s = jnp.cos(psi), jnp.sin(psi)
    e = bji.preload_offset(paper_bearing, 10e3, W)
    inp = bji.ball_inputs(paper_bearing, q, c, s, 0.04, 1.0, e)
    a = bji.solve_balls(inp, ctx)
    b = bji.solve_balls_optimistix(inp, ctx)
    assert bool(jnp.all(a.converged)) and bool(jnp.all(b.converged))
    np.testing.assert_allclose(a.x_r, b.x_r, rtol=1e-12)
    np.testing.assert_allclose(a.x_z, b.x_z, rtol=1e-12)
    np.testing.assert_allclose(a.inner_force, b.inner_force, rtol=1e-10)

    # and their derivatives w.r.t. the geometry
    def f(route, dz):
        i = eqx.tree_at(lambda t: t.delta_z, inp, inp.delta_z + dz)
        return jnp.sum(route(i, ctx).inner_force)

    ga = jax.grad(lambda d: f(bji.solve_balls, d))(0.0)
    gb = jax.grad(lambda d: f(bji.solve_balls_optimistix, d))(0.0)
    assert_rel(ga, gb, 1e-8, "d force / d delta_z, two routes")


def test_contact_loss_gives_zero_force_and_finite_gradient(paper_bearing):
    ctx = bji.context_from_bearing(paper_bearing, W, 0.0, centrifugal=False, gyroscopic=False)
    a = paper_bearing.curvature_centre_distance
    a0 = paper_bearing.free_contact_angle
    li, lo = paper_bearing.inner_ball_offset, paper_bearing.outer_ball_offset

    def force(gap):  # gap < 0: the groove centres are closer than in contact: no load
        inp = bji.BallInputs(
            a * jnp.cos(a0)[None], (a * jnp.sin(a0) + gap)[None], li[None], lo[None]
        )
        st = bji.solve_balls(inp, ctx)
        return st.inner_force[0], st

    for gap in (-1e-6, 0.0):
        f, st = force(gap)
        assert float(f) == 0.0
        g = jax.grad(lambda x: force(x)[0])(gap)
        assert np.isfinite(float(g)) and float(g) == 0.0
        assert np.all(np.isfinite(np.asarray(st.x_r)))
        assert not bool(st.loaded[0]) or gap == 0.0
    # With centrifugal force a ball wedges between the races even with some axial play (both
    # contacts loaded, off the line of the groove centres) ...
    ctx_c = bji.context_from_bearing(paper_bearing, W, 0.0)
    inp = bji.BallInputs(a * jnp.cos(a0)[None], (a * jnp.sin(a0) - 5e-6)[None], li[None], lo[None])
    st = bji.solve_balls(inp, ctx_c)
    assert bool(st.converged[0]) and float(st.inner_force[0]) > 0
    # ... and with a large play it leaves the inner race and rests at the outer groove bottom,
    # the outer contact carrying the centrifugal force alone.
    inp = bji.BallInputs(a * jnp.cos(a0)[None], (a * jnp.sin(a0) - 3e-4)[None], li[None], lo[None])
    st = bji.solve_balls(inp, ctx_c)
    assert bool(st.converged[0]) and float(st.inner_force[0]) == 0.0
    assert_rel(
        st.outer_force[0] * jnp.cos(st.outer_contact_angle[0])
        + 2
        * st.gyroscopic_moment[0]
        / paper_bearing.ball_diameter
        * jnp.sin(st.outer_contact_angle[0]),
        st.centrifugal_force[0],
        1e-9,
        "outer contact carries F_c",
    )
    assert abs(float(st.outer_contact_angle[0])) < 1e-6


@pytest.mark.slow  # several statics compiles (17 s)
def test_unloaded_balls_raise(paper_spindle, paper_bearing):
    # Under a pure axial load every ball carries P/Z > 0 by construction; a rotor pushed
    # radially by 60 um (the contact deflections are ~8 um) unloads the balls on one side.
    # (With F_c the balls stay wedged between the races even at 200 um, a real effect.)
    still = bj.presets.jang_jeong_2004(centrifugal=False, gyroscopic=False)
    with pytest.raises(bj.SolverError, match="lost contact with the inner race") as info:
        bj.spindle_operating_point(still, q=[60e-6, 0.0, 0.0, 0.0, 0.0])
    assert info.value.result == bj.RESULTS.contact_lost
    # A position preload set at rest is *tightened* at speed: centrifugal force wedges the
    # balls between the races (a known effect of rigid preload), so the load rises.
    op = bj.operating_point(paper_bearing, 1e3, 20000.0, preload_mode="position")
    assert float(op.axial_load) > 5e3


# ---- implicit gradients against central finite differences (1e-5 relative) ------------


def test_grad_cage_frequency_wrt_preload(paper_bearing):
    f = lambda p: bj.operating_point(paper_bearing, p, RPM, throw=False).cage_frequency
    g = jax.grad(f)(10e3)
    assert_rel(g, central_difference(f, 10e3, 10.0), 1e-5, "d f_c / d preload")
    assert float(g) != 0.0


def test_grad_inner_contact_angle_wrt_speed(paper_bearing):
    f = lambda n: bj.operating_point(paper_bearing, 10e3, n, throw=False).inner_contact_angle
    g = jax.grad(f)(RPM)
    assert_rel(g, central_difference(f, RPM, 0.1), 1e-5, "d alpha_i / d speed")
    assert float(g) > 0


@pytest.mark.slow
def test_grad_through_preload_solve(paper_bearing):
    f = lambda p: bji.preload_offset(paper_bearing, p, W)
    g = jax.grad(f)(10e3)
    assert_rel(g, central_difference(f, 10e3, 10.0), 1e-5, "d offset / d preload")
    assert float(g) > 0


@pytest.mark.slow
def test_grad_stiffness_wrt_ball_diameter(paper_spindle):
    def kxx(d):
        bs = tuple(eqx.tree_at(lambda b: b.ball_diameter, b, d) for b in paper_spindle.bearings)
        return bj.rotor_stiffness(eqx.tree_at(lambda s: s.bearings, paper_spindle, bs))[0, 0]

    d0 = 22.23e-3
    # Compiled: eager dispatch of the nested implicit solves took 190 s in CI, compiled about
    # 100 s (most of it the gradient's compilation).
    g = jax.jit(jax.grad(kxx))(d0)
    assert_rel(g, central_difference(jax.jit(kxx), d0, 1e-7), 1e-5, "d k_xx / d D")
