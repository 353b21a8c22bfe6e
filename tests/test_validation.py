"""Bad input to the time solve is refused up front, by name; failures carry a reason."""

import warnings

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import bearingjax as bj

Z = 16


@pytest.fixture(scope="module")
def model(paper_spindle):
    return bj.prepare(paper_spindle)


def inner16(amp=1e-6):
    return bj.Waviness(Z, inner_radial=bj.RaceWaviness.single(16, amp))


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(duration=float("nan")), "duration"),
        (dict(duration=float("inf")), "duration"),
        (dict(transient=float("nan")), "transient"),
        (dict(transient=-0.1), "transient"),
        (dict(duration="0.1"), "duration .* real number"),
        (dict(sample_rate="20k"), "sample_rate"),
        (dict(rtol=-1e-7), "rtol"),
        (dict(rtol=0.0), "rtol"),
        (dict(atol=0.0), "atol"),
        (dict(y0=jnp.zeros(5)), r"y0 must have shape \(10,\)"),
        (dict(y0=jnp.full(10, jnp.nan)), "y0 contains NaN"),
        (dict(max_steps=0), "max_steps"),
        (dict(duration=1000.0), "would take about .* h .* max_simulated_time"),
    ],
)
def test_simulate_refuses_bad_settings(model, kw, match):
    kw = {"duration": 0.01, "transient": 0.0, **kw}
    with pytest.raises((ValueError, TypeError), match=match):
        bj.simulate(model, (inner16(), None), **kw)


def test_long_run_limit_can_be_raised(model):
    with pytest.raises(ValueError, match="max_simulated_time = 20"):
        bj.simulate(model, None, duration=30.0, sample_rate=100.0)
    with pytest.raises(ValueError, match="max_output_bytes"):
        bj.simulate(model, None, duration=10.0, sample_rate=1e7, max_simulated_time=100.0)


@pytest.mark.parametrize(
    "waviness, match",
    [
        (inner16(), "single Waviness"),
        ((inner16(),), "1 entries but the spindle has 2 bearings"),
        ((inner16(), None, None), "3 entries"),
        ((bj.Waviness(12), None), "for 12 balls but bearing 0 has 16"),
        ((None, "w"), r"waviness\[1\] must be a Waviness"),
        ((inner16(1.0), None), "amplitudes are in metres"),
    ],
)
def test_simulate_refuses_bad_waviness(model, waviness, match):
    with pytest.raises((ValueError, TypeError), match=match):
        bj.simulate(model, waviness, duration=0.01, transient=0.0)


def test_waviness_refuses_bad_values():
    with pytest.raises(ValueError, match="order must be an integer"):
        bj.RaceWaviness.single(16.5, 1e-6)
    assert bj.RaceWaviness.single(16.0, 1e-6).orders == (16,)
    assert bj.RaceWaviness.single(np.int64(16), 1e-6).orders == (16,)
    with pytest.raises(ValueError, match="NaN or inf"):
        bj.RaceWaviness.single(16, float("nan"))
    with pytest.raises(ValueError, match="must be >= 0"):
        bj.RaceWaviness.single(16, -1e-6)
    with pytest.raises(ValueError, match="NaN or inf"):
        bj.BallWaviness((2,), jnp.full((Z, 1), jnp.nan), jnp.zeros((Z, 1)))
    with pytest.raises(ValueError, match="one row per ball"):
        bj.Waviness(Z, oversize=jnp.zeros(12))
    with pytest.raises(ValueError, match="distinct"):
        bj.RaceWaviness((16, 16), jnp.zeros(2), jnp.zeros(2))
    # Tracers are not checked (they are checked where they become concrete).
    jax.jit(lambda a: bj.RaceWaviness((3,), a, jnp.zeros(1)).amplitudes)(jnp.array([-1.0]))


def test_prepare_refuses_bad_input(paper_spindle, paper_bearing):
    with pytest.raises(TypeError, match="Spindle.two_bearing"):
        bj.prepare(paper_bearing)
    with pytest.raises(ValueError, match="numerical_damping"):
        bj.prepare(paper_spindle, numerical_damping=-1e-5)
    with pytest.raises(ValueError, match="5x5"):
        bj.prepare(paper_spindle, damping=jnp.eye(3))
    with pytest.raises(ValueError, match="positive semi-definite"):
        bj.prepare(paper_spindle, damping=-jnp.eye(5))
    with pytest.raises(ValueError, match="layout"):
        bj.prepare(paper_spindle, layout="rows")
    with pytest.raises(ValueError, match="newton_steps"):
        bj.prepare(paper_spindle, newton_steps=0)


# Slow (a simulation compiled for its 2 kHz output alone): default suite under 5 min.
@pytest.mark.slow
def test_aliasing_warns_with_the_line(model):
    with pytest.warns(bj.AliasingWarning, match=r"I line at 1[34]\d\d\.\d Hz"):
        bj.simulate(model, (inner16(), None), duration=0.004, transient=0.0, sample_rate=2000.0)
    # Above twice the line: no warning (the check simulate runs first, without a second
    # compile of the simulation for another output length).
    from bearingjax._dynamics import _check_aliasing

    with warnings.catch_warnings():
        warnings.simplefilter("error", bj.AliasingWarning)
        _check_aliasing(model, (inner16(), None), 4000.0)


@pytest.fixture(scope="module")
def slow_model():
    """1000 N at 1000 rpm without F_c and M_G: a ball whose groove centres come apart has no
    equilibrium (with F_c the ball wedges outward and keeps both contacts)."""
    sp = bj.presets.jang_jeong_2004(
        speed_rpm=1000.0, preload=1000.0, centrifugal=False, gyroscopic=False
    )
    return bj.prepare(sp)


def one(a):
    return bj.Waviness(Z, inner_radial=bj.RaceWaviness((1,), jnp.stack([a]), jnp.zeros(1)))


def test_unloading_sample_fails_fast_with_its_code(slow_model):
    """Waviness larger than the contact deflection unloads a ball: the solve stops within a few
    dozen rejected steps (not max_steps) with contact_lost; throw=True raises that reason."""
    big = (one(jnp.asarray(10e-6)), None)
    res = bj.simulate(slow_model, big, duration=0.005, transient=0.0, throw=False)
    assert bj.code_names(res.result) == "contact_lost", bj.code_names(res.result)
    assert not bool(res.success)
    assert int(res.rejected_steps) < 200, int(res.rejected_steps)
    with pytest.raises(bj.SolverError, match="lost contact"):
        bj.simulate(slow_model, big, duration=0.005, transient=0.0)


# Slow (a vmapped simulation compile); the unloading code alone stays in the default suite.
@pytest.mark.slow
def test_codes_per_sample_under_vmap(slow_model):
    """One sample in a batch unloads a ball: it alone carries contact_lost; the others equal
    their runs alone, and their smallest contact load is the physical one."""
    amps = jnp.array([0.5e-6, 10e-6, 1e-6])

    def run(a):
        return bj.simulate(
            slow_model,
            (one(a), None),
            duration=0.004,
            transient=0.0,
            sample_rate=10_000,
            throw=False,
        )

    batch = jax.vmap(run)(amps)
    assert list(bj.code_names(batch.result)) == ["successful", "contact_lost", "successful"]
    alone = run(amps[2])
    loads = np.asarray(alone.loads)
    np.testing.assert_allclose(
        np.asarray(batch.loads[2]), loads, rtol=1e-6, atol=1e-6 * float(np.ptp(loads))
    )
    np.testing.assert_allclose(
        np.asarray(batch.min_contact_load[2]), np.asarray(alone.min_contact_load), rtol=1e-6
    )
    # Larger waviness, smaller smallest contact load (bearing 0 carries it).
    assert 0 < float(batch.min_contact_load[2, 0]) < float(batch.min_contact_load[0, 0])


@pytest.mark.slow
def test_one_structure_compiles_once():
    """Other values of one structure reuse the compiled programs: damping None vs a matrix,
    other preloads and speeds, other waviness amplitudes and phases."""
    from bearingjax._dynamics import TRACE_COUNTS

    b = bj.BallBearing.from_mm(9, 12.0, 60.0, 6.2, 6.3, 0.1)  # a structure no other test uses
    rotor = bj.Rotor(1.0, 2e-3, 1e-3)
    before = dict(TRACE_COUNTS)
    models = [
        bj.prepare(bj.Spindle.two_bearing(rotor, b, 0.06, pre, rpm), damping=d)
        for pre, rpm, d in ((2e3, 6000.0, None), (3e3, 8000.0, jnp.eye(5)), (2.5e3, 7000.0, None))
    ]
    assert TRACE_COUNTS["prepare"] - before.get("prepare", 0) == 1
    for a, ph in ((1e-6, 0.0), (0.3e-6, 1.0)):
        w = bj.Waviness(9, inner_radial=bj.RaceWaviness.single(7, a, ph))
        bj.simulate(models[0], (w, None), duration=0.002, transient=0.0, sample_rate=40_000)
    assert TRACE_COUNTS["simulate"] - before.get("simulate", 0) == 1


@pytest.mark.slow
def test_progress_meter_changes_nothing(model):
    """simulate(progress=True) shows Diffrax's meter from inside the compiled solve, also under
    vmap, and returns the same numbers."""
    kw = dict(duration=0.002, transient=0.0, sample_rate=20_000)
    plain = bj.simulate(model, (inner16(), None), **kw)
    shown = bj.simulate(model, (inner16(), None), progress=True, **kw)
    np.testing.assert_array_equal(np.asarray(shown.loads), np.asarray(plain.loads))

    def run(a):
        w = bj.Waviness(Z, inner_radial=bj.RaceWaviness((16,), jnp.stack([a]), jnp.zeros(1)))
        return bj.simulate(model, (w, None), progress=True, throw=False, **kw).loads

    batch = jax.vmap(run)(jnp.array([1e-6, 0.5e-6]))
    # A batch steps its members together: they agree to the integration tolerance.
    loads = np.asarray(plain.loads)
    err = np.max(np.abs(np.asarray(batch[0]) - loads), axis=0)
    assert np.all(err <= 1e-6 * np.ptp(loads, axis=0) + 1e-9), err
