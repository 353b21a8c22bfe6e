"""The JAX model against the independent numpy reference (``bearingjax._reference``).

The reference recomputes everything from the inputs (Hertz constants, preload offset, operating
point, stiffness, Eq 10 with both races entering as differences, ball equilibria to
convergence), so agreement to round-off checks the whole chain of Eqs 1-23.

Norm: for the right-hand side, the rate half ``y'[:5]`` and the acceleration half ``y'[5:]``
separately, ``max |f_ref - f_bj| / max |f_bj|`` (relative max-norm); both must be below 1e-8.
Loads: ``max |L_ref - L_bj| / max |L_bj|`` over all bearings and components below 1e-10.

Sizes: two spindles (the paper's, and a 12-ball back-to-back pair), three waviness sets, four
states each (two random ~1 um / 1 unit, two realistic ~0.1 um about the operating point).
"""

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax import _reference

TOL_RHS = 1e-8
TOL_LOADS = 1e-10


def _twelve_ball_spindle():
    bearing = bj.BallBearing.from_mm(12, 12.7, 70.0, 6.6, 6.73, 0.15)
    rotor = bj.Rotor(mass=1.2, transverse_inertia=4e-3, polar_inertia=1.5e-3)
    return bj.Spindle.two_bearing(
        rotor, bearing, span=0.1, preload=2000.0, speed_rpm=12_000.0, arrangement="back_to_back"
    )


def _twelve_ball_waviness():
    """Every kind of imperfection: both races radial and axial (outer axial with two orders,
    so the Eq 10 sign of q_o is exercised), ball waviness and oversize."""
    z = 12
    rng = np.random.default_rng(3)
    left = bj.Waviness(
        z,
        inner_radial=bj.RaceWaviness.single(11, 0.3e-6, 0.4),
        outer_radial=bj.RaceWaviness.single(13, 0.3e-6, 1.1),
        inner_axial=bj.RaceWaviness.single(12, 0.2e-6, -0.7),
        outer_axial=bj.RaceWaviness((3, 12), jnp.array([0.4e-6, 0.3e-6]), jnp.array([0.2, 2.0])),
        balls=bj.BallWaviness.uniform(z, 2, 0.2e-6, seed=5),
        oversize=jnp.asarray(rng.uniform(-0.2e-6, 0.2e-6, z)),
    )
    right = bj.Waviness(
        z,
        outer_axial=bj.RaceWaviness.single(12, 0.5e-6, 0.3),
        oversize=jnp.asarray(rng.uniform(-0.2e-6, 0.2e-6, z)),
    )
    return (left, right)


def _states(seed):
    """(t, y) pairs: two random (scaled units ~1: 1 um, 1 urad, 1 um/ms) and two realistic
    (about the operating point: ~0.1 um, ~1 urad, rates of a ~2 kHz motion of that size)."""
    rng = np.random.default_rng(seed)
    out = [(rng.uniform(0, 0.02), rng.normal(0.0, 1.0, 10)) for _ in range(2)]
    for _ in range(2):
        q = np.concatenate([rng.normal(0, 0.1, 3), rng.normal(0, 1.0, 2)])
        out.append((rng.uniform(0, 0.02), np.concatenate([q, 2.0 * rng.normal(0, 1.0, 5) * q])))
    return out


_vf = eqx.filter_jit(bji.vector_field)
_loads = eqx.filter_jit(bji.bearing_loads_at)


def _compare(model, wav, ref, seed):
    worst = {"rates": 0.0, "accelerations": 0.0, "loads": 0.0}
    for t, y in _states(seed):
        f_bj = np.asarray(_vf(jnp.asarray(t), jnp.asarray(y), (model, wav)))
        f_np = ref.rhs(t, y)
        for name, sl in (("rates", slice(0, 5)), ("accelerations", slice(5, 10))):
            rel = np.max(np.abs(f_np[sl] - f_bj[sl])) / np.max(np.abs(f_bj[sl]))
            worst[name] = max(worst[name], float(rel))
        q = y[:5] * _reference.Q_SCALE
        l_bj, ok = _loads(model, jnp.asarray(t), jnp.asarray(q), wav)
        l_np, ok_np = ref.loads(t, q)
        assert bool(ok) and ok_np
        rel = np.max(np.abs(l_np - np.asarray(l_bj))) / np.max(np.abs(np.asarray(l_bj)))
        worst["loads"] = max(worst["loads"], float(rel))
    return worst


def _assert_matches(model, wav, ref, seed):
    """The operating point (offsets, cage speeds), the stiffness and the right-hand side and
    loads of `model` against the reference, recomputed from the inputs alone."""
    for k, bm in enumerate(model.bearings):
        assert ref.offsets[k] == pytest.approx(float(bm.offset), rel=1e-12)
        assert ref.cage_speeds[k] == pytest.approx(float(bm.cage_speed), rel=1e-12)
    k_bj = np.asarray(model.stiffness)
    assert np.max(np.abs(ref.stiffness - k_bj)) < 1e-10 * np.max(np.abs(k_bj))
    worst = _compare(model, wav, ref, seed=seed)
    assert worst["rates"] < TOL_RHS and worst["accelerations"] < TOL_RHS, worst
    assert worst["loads"] < TOL_LOADS, worst


@pytest.fixture(scope="module")
def paper_model():
    return bj.prepare(bj.presets.jang_jeong_2004())


@pytest.mark.parametrize("case", [1, 2])
def test_rhs_matches_numpy_reference_paper_cases(paper_model, case):
    wav = bj.presets.jang_jeong_2004_case(case)
    ref = _reference.ReferenceRotor.from_model(paper_model, wav)
    _assert_matches(paper_model, wav, ref, seed=case)


@pytest.mark.slow
def test_rhs_matches_numpy_reference_twelve_balls_all_waviness():
    spindle = _twelve_ball_spindle()
    model = bj.prepare(spindle)
    wav = _twelve_ball_waviness()
    ref = _reference.ReferenceRotor(spindle, wav)
    worst = _compare(model, wav, ref, seed=12)
    assert worst["rates"] < TOL_RHS and worst["accelerations"] < TOL_RHS, worst
    assert worst["loads"] < TOL_LOADS, worst
    # The comparison has teeth: the old sign of the outer-race axial waviness (q_i + q_o)
    # in the reference is visible far above the tolerance.
    flipped = tuple(
        eqx.tree_at(lambda w: w.outer_axial.amplitudes, w, -w.outer_axial.amplitudes) for w in wav
    )
    ref_old = _reference.ReferenceRotor(spindle, flipped)
    t, y = _states(12)[2]
    f_bj = np.asarray(_vf(jnp.asarray(t), jnp.asarray(y), (model, wav)))
    rel = np.max(np.abs(ref_old.rhs(t, y)[5:] - f_bj[5:])) / np.max(np.abs(f_bj[5:]))
    assert rel > 1e3 * TOL_RHS


def test_external_loads_match_numpy_reference(paper_spindle):
    """A point load off the mass centre with all components and a moment, and an unbalance:
    the static equilibrium (Newton on both sides) and the right-hand side with the loads."""
    load = bj.PointLoad((300.0, -1500.0, 800.0), station=0.015, moment=(5.0, -3.0))
    model = bj.prepare(eqx.tree_at(lambda s: s.loads, paper_spindle, (load,)))
    ref = _reference.ReferenceRotor.from_model(model)
    q_bj = np.asarray(model.static_q)
    q_np = ref.static_equilibrium()
    assert np.max(np.abs(q_np - q_bj)) < 1e-9 * np.max(np.abs(q_bj)), (q_np, q_bj)
    worst = _compare(model, None, ref, seed=7)
    assert worst["rates"] < TOL_RHS and worst["accelerations"] < TOL_RHS, worst
    unb = bj.Unbalance(3e-5, station=-0.01, phase=0.7)
    model_u = bj.prepare(eqx.tree_at(lambda s: s.loads, paper_spindle, (unb,)))
    worst = _compare(model_u, None, _reference.ReferenceRotor.from_model(model_u), seed=8)
    assert worst["rates"] < TOL_RHS and worst["accelerations"] < TOL_RHS, worst


def test_inner_race_control_matches_numpy_reference(paper_model):
    """Inner-race control (friction 2 M_G / D at the inner contact, on the rotor's ring):
    the preload offset, the operating point, the stiffness and the right-hand side with
    waviness, as for the paper's hypothesis. The paper's spindle at 10000 rpm, where the
    hypothesis changes the cage speed by 10 % (tests/test_race_control.py)."""
    model = bj.prepare(bj.presets.jang_jeong_2004(race_control="inner"))
    wav = bj.presets.jang_jeong_2004_case(1)
    ref = _reference.ReferenceRotor.from_model(model, wav)
    _assert_matches(model, wav, ref, seed=3)
    # The friction term has teeth: the paper's hypothesis differs far above the tolerance.
    outer = _reference.ReferenceRotor.from_model(paper_model, wav)
    assert abs(outer.cage_speeds[0] / ref.cage_speeds[0] - 1) > 0.05


def test_outer_ring_rotation_matches_numpy_reference(paper_model):
    """The rotor carrying the outer rings (`rotating="outer"`): the rotor's ring is the
    controlling one, so the friction 2 M_G / D at the outer contact acts on the rotor; the
    rigid motion moves the outer groove centres; the race angles of the waviness turn with
    the outer race. Preload offsets, cage speeds, stiffness and right-hand side with case 2's
    waviness (inner race order 15 still, outer race order 16 turning)."""
    model = bj.prepare(dataclasses.replace(paper_model.spindle, rotating="outer"))
    wav = bj.presets.jang_jeong_2004_case(2)
    ref = _reference.ReferenceRotor.from_model(model, wav)
    _assert_matches(model, wav, ref, seed=4)
