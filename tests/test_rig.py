"""The ISO 15242 rig (bearingjax.presets.iso15242_rig): one bearing, the outer ring the moving
body, the axial test load a thrust (Spindle.thrust). Its statics against the axial balance of
the inner ring, its axial mode against the bearing's own load-deflection curve, the numpy
reference, and the time solve against the frequency-domain path."""

import jax.numpy as jnp
import numpy as np
import pytest
from test_spectral import worst_line_errors

import bearingjax as bj
from bearingjax import _reference
from bearingjax.internal import bearing_loads_at


@pytest.fixture(scope="module")
def rig():
    return bj.presets.iso15242_rig()


def test_iso_rig_in_the_numpy_reference(rig):
    """The rig in the independent numpy model (no compilation): its own thrust is the test
    load, the outer ring stays centred, and its axial stiffness is the bearing's own
    load-deflection slope `dP/de` (the preload solve's offsets at P +- 0.1 N)."""
    p = bj.presets.ISO15242_AXIAL_LOADS["6304"]
    assert float(rig.thrust) == p
    ref = _reference.ReferenceRotor(rig)
    assert ref._constant[2] == pytest.approx(p, rel=1e-10)
    assert np.max(np.abs(ref.static_equilibrium())) < 1e-15
    e = [_reference.preload_offset(ref.geoms[0], p + h, ref.speed, *ref.flags) for h in (-0.1, 0.1)]
    assert ref.stiffness[2, 2] == pytest.approx(0.2 / (e[1] - e[0]), rel=1e-5)
    # A single deep-groove bearing couples the ring's radial motion and tilt.
    assert abs(ref.stiffness[0, 4]) > 1e-3 * np.sqrt(ref.stiffness[0, 0] * ref.stiffness[4, 4])


@pytest.mark.slow
def test_iso_rig_statics_modes_and_time_solve(rig):
    """The library against the reference and the ball balance, then inner-race waviness: the
    spectral engine's first- and second-order lines against the time solve started on its
    steady state (where the thrust enters the equations of motion and must hold the ring)."""
    p = bj.presets.ISO15242_AXIAL_LOADS["6304"]
    damping = bj.modal_damping(rig, 0.02)
    model = bj.prepare(rig, damping=damping)
    loads, ok = bearing_loads_at(model, 0.0, jnp.zeros(5), None)
    assert bool(ok)
    # The thrust holds the centred outer ring: the bearing pushes back with the test load.
    assert np.allclose(np.asarray(loads[0]), [0.0, 0.0, -p, 0.0, 0.0], atol=1e-9 * p)
    # The inner ring's axial balance, ball by ball: Z Q_i sin(alpha_i) = P.
    (op,) = bj.spindle_operating_point(rig)
    b = op.balls
    z = rig.bearings[0].n_balls
    assert np.allclose(z * np.asarray(b.inner_force * b.sin_inner), p, rtol=1e-10)
    alpha = np.degrees(np.arcsin(np.asarray(b.sin_inner)))
    assert np.all((alpha > 9.1) & (alpha < 30.0))  # above the free contact angle
    ref = _reference.ReferenceRotor(rig)
    k = np.asarray(bj.rotor_stiffness(rig))
    assert np.max(np.abs(ref.stiffness - k)) < 1e-7 * np.max(np.abs(k))
    modes = bj.natural_frequencies(rig)
    axial = next(m.frequency for m in modes if m.kind == "axial")
    assert axial == pytest.approx(np.sqrt(ref.stiffness[2, 2] / rig.rotor.mass) / (2 * np.pi))
    assert 1000.0 < axial < 3000.0  # measured 1890 Hz
    # Inner-race orders 3 and 8 (= Z + 1): the principal radial line at Z (f_i - f_c) + f_i,
    # second-order ones at the sums, differences and harmonics.
    w = (bj.Waviness(z, inner_radial=bj.RaceWaviness((3, 8), [0.05e-6, 0.05e-6], [0.0, 1.0])),)
    res = bj.spectral_response(model, w)
    assert float(res.residual) < 1e-3  # measured 8.5e-5
    line = res.line_table("x", 1e-3)[0]
    f_i = float(op.inner_race_frequency)
    assert line.frequency == pytest.approx(z * (f_i - fc(op)) + f_i, rel=1e-9)
    sim = bj.simulate(model, w, duration=2.0 / fc(op), transient=0.0, y0="steady")
    assert sim.success
    worst, labels = worst_line_errors(res, sim, ("x", "y", "Fx[0]", "Fy[0]"), 1e-3)
    assert worst[1] < 1e-4 and worst[2] < 1e-3, worst  # measured about 1e-7 and 4e-5
    assert "6f_i-7f_c" in labels, labels
    z_t = np.asarray(sim.q[:, 2])
    assert np.ptp(z_t) < 1e-5 * np.ptp(np.asarray(sim.q[:, 0]))  # the thrust holds it axially


def fc(op):
    return float(op.cage_frequency)


@pytest.mark.slow
def test_iso_rig_monte_carlo_pass_rate(rig):
    """A waviness tolerance -> the rig's band levels -> the pass rate. Inner-race waviness of
    orders 2-20 (power law, Rayleigh): the radial velocity's low and medium bands (where its
    lines fall at 1800 rpm) scale with the tolerance (first order dominates: x2 in the median,
    the same seeds), and the pass rate against fixed limits falls as the tolerance grows."""
    sm = bj.spectral_model(bj.prepare(rig, damping=bj.modal_damping(rig, 0.02)))
    cols = [f"b0.velocity_radial.{b}" for b in ("low", "medium")]
    runs = []
    for tol in (0.1e-6, 0.2e-6):
        orders = bj.OrderLaw.power_law(range(2, 21), 1.0, tol)
        dist = bj.WavinessDistribution(7, inner_radial=orders)
        runs.append(bj.monte_carlo(sm, dist, 24, method="spectral", progress=False))
    for r in runs:
        assert r.failures["count"] == 0 and not r.table["fallback"].any()
    for c in cols:
        ratio = runs[1].table[c] / runs[0].table[c]
        # The second order (sum and difference lines, x4) moves single bearings (measured:
        # up to 2.13 in the medium band) but not the median.
        assert abs(np.median(ratio) - 2.0) < 0.02 and np.all(np.abs(ratio - 2.0) < 0.2), (c, ratio)
    # Limits at 1.3x the medians of the smaller tolerance (measured: 28 and 11 um/s).
    limits = {c: 1.3 * float(np.median(runs[0].table[c])) for c in cols}
    assert 5e-6 < limits[cols[0]] < 1e-4
    rates = [r.pass_rate(limits) for r in runs]
    assert rates[0]["p"] > 0.5 > rates[1]["p"]
    assert rates[0]["low"] < rates[0]["p"] < rates[0]["high"]
    assert rates[0]["p"] <= min(rates[0]["by_column"].values())
