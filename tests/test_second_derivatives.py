"""Second derivatives through the implicit solves, each against central differences of an exact
first derivative (relative 1e-5).

- the ball equilibrium (``solve_balls``, recursive implicit JVP): d2/d(delta_z)2,
  d2/d(inner speed)2 and the mixed derivative of ``x_r``, ``x_z`` and the inner force;
- the rotor stiffness ``K_zz`` (itself a first derivative of the load, by forward-mode AD):
  dK_zz/d(preload, speed, pitch diameter, clearance), against central differences of K_zz;
- a Hessian-vector product (forward over reverse, ``jax.jvp(jax.grad(f))``) through the vector
  field w.r.t. two waviness amplitudes and the state, against central differences of the
  gradient;
- the same through ``simulate`` (AC power of an axial force over 5 ms): slow, and marked
  ``xfail(strict=False)``: see its reason (the adaptive solve, not the model, is the problem);
- a second-order line of the spectral engine w.r.t. the speed and the preload (forward mode
  through the operating point, the linearisation, the implicit Hessians and H(omega)): slow.

Steps: the ball quantities vary on the scale of the contact deflection (~20 um), so
``h = 1e-8 m`` in delta_z (truncation ~(h/delta)^2 ~ 1e-7, round-off ~1e-12); speeds and
stiffness parameters use relative steps of 1e-3 to 1e-4 (they vary on their own scale). All
evaluation points are jnp arrays, so nothing recompiles per point.
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import assert_rel

import bearingjax as bj
import bearingjax.internal as bji
from bearingjax._ball import BallInputs

TOL = 1e-5


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# ---- ball equilibrium --------------------------------------------------------------------------
def _ball_outputs(theta, bearing):
    """``(x_r, x_z, inner force)`` of the centred ball at ``theta = (delta_z, inner speed)``."""
    dz, wi = theta[0], theta[1]
    ctx = bji.context_from_bearing(bearing, wi, jnp.zeros(()))
    dr = bearing.inner_groove_centre_radius - bearing.outer_groove_centre_radius
    inp = BallInputs(dr, dz, bearing.inner_ball_offset, bearing.outer_ball_offset)
    s = bji.solve_balls(inp, ctx)
    return jnp.stack([s.x_r, s.x_z, s.inner_force])


def test_ball_equilibrium_second_derivatives(paper_bearing):
    b = paper_bearing
    dz0 = float(b.curvature_centre_distance * jnp.sin(b.free_contact_angle)) + 5e-6
    theta0 = jnp.array([dz0, 10_000 * 2 * np.pi / 60])
    f = lambda th: _ball_outputs(th, b)  # noqa: E731
    # One compiled function: the exact Jacobian (3, 2) and its derivative along `e`.
    jac_and_dir = jax.jit(lambda th, e: jax.jvp(jax.jacfwd(f), (th,), (e,)))
    assert float(f(theta0)[2]) > 0
    steps = (1e-8, 1e-3 * float(theta0[1]))
    second = []
    for j, h in enumerate(steps):
        e = jnp.zeros(2).at[j].set(1.0)
        _, ad = jac_and_dir(theta0, e)  # d/dtheta_j of the Jacobian, (3, 2)
        fd = (jac_and_dir(theta0 + h * e, e)[0] - jac_and_dir(theta0 - h * e, e)[0]) / (2 * h)
        for i, name in enumerate(["x_r", "x_z", "inner force"]):
            rel = _rel(ad[i], fd[i])
            assert rel < TOL, (
                f"d/dtheta_{j} of d({name})/dtheta: AD {ad[i]} vs FD {fd[i]} ({rel:.2e})"
            )
        second.append(np.asarray(ad))
    # Symmetry of the mixed derivative (exact rules give it to round-off).
    assert _rel(second[0][:, 1], second[1][:, 0]) < 1e-9


# ---- stiffness ---------------------------------------------------------------------------------
def _kzz(theta, spindle):
    """``K_zz`` of the rotor at ``theta = (preload, speed, pitch diameter, clearance)``."""
    b = spindle.bearings[0]
    b = eqx.tree_at(lambda b: (b.pitch_diameter, b.diametral_clearance), b, (theta[2], theta[3]))
    sp = eqx.tree_at(
        lambda s: (s.preload, s.speed, s.bearings), spindle, (theta[0], theta[1], (b, b))
    )
    return bj.rotor_stiffness(sp)[2, 2]


@pytest.mark.slow
def test_stiffness_derivatives(paper_spindle):
    b = paper_spindle.bearings[0]
    theta0 = jnp.array(
        [
            float(paper_spindle.preload),
            float(paper_spindle.speed),
            float(b.pitch_diameter),
            float(b.diametral_clearance),
        ]
    )
    # One compiled function: K_zz and its exact derivative along `e` (a second derivative of
    # the load, since K_zz is the forward-mode derivative of the load).
    kzz_and_dir = jax.jit(lambda th, e: jax.jvp(lambda t: _kzz(t, paper_spindle), (th,), (e,)))
    names = ["preload", "speed", "pitch diameter", "clearance"]
    rel_steps = [1e-3, 1e-3, 1e-4, 1e-4]
    for j, (name, r) in enumerate(zip(names, rel_steps)):
        h = r * float(theta0[j])
        e = jnp.zeros(4).at[j].set(1.0)
        ad = float(kzz_and_dir(theta0, e)[1])
        fd = (
            float(kzz_and_dir(theta0 + h * e, e)[0]) - float(kzz_and_dir(theta0 - h * e, e)[0])
        ) / (2 * h)
        rel = abs(ad - fd) / abs(fd)
        assert rel < TOL, f"dK_zz/d{name}: AD {ad:.9e} vs FD {fd:.9e} ({rel:.2e})"


# ---- Hessian-vector product through the time simulation ---------------------------------------
DURATION = 0.005  # s, 100 samples at 20 kHz from the static equilibrium


def _ac_power(amps, model, adjoint):
    """AC power of the right bearing's axial force, ``sum (F_z - mean F_z)^2`` (N^2), for case 2
    with inner (left, l = 15) and outer (right, l = 16) radial amplitudes ``amps`` (um)."""
    wav = bj.presets.jang_jeong_2004_case(2)
    wav = (
        eqx.tree_at(lambda w: w.inner_radial.amplitudes, wav[0], amps[:1] * 1e-6),
        eqx.tree_at(lambda w: w.outer_radial.amplitudes, wav[1], amps[1:] * 1e-6),
    )
    res = bj.simulate(
        model,
        wav,
        duration=DURATION,
        transient=0.0,
        dt0=2e-6,
        stepsize_controller=diffrax.ConstantStepSize(),
        max_steps=int(DURATION / 2e-6) + 10,
        adjoint=adjoint,
        throw=False,
    )
    fz = res.axial_force(1)
    return jnp.sum((fz - jnp.mean(fz)) ** 2)


def _vf_objective(x, t, model):
    """``sum(acceleration part of vector_field^2)`` at state ``x[2:]`` for case 2 with the two
    radial amplitudes ``x[:2]`` (um)."""
    base = bj.presets.jang_jeong_2004_case(2)
    wav = (
        eqx.tree_at(lambda w: w.inner_radial.amplitudes, base[0], x[:1] * 1e-6),
        eqx.tree_at(lambda w: w.outer_radial.amplitudes, base[1], x[1:2] * 1e-6),
    )
    dy = bji.vector_field(t, x[2:], (model, wav))
    return jnp.sum(dy[5:] ** 2)


@pytest.mark.slow
def test_vector_field_hessian_vector_product(paper_spindle):
    """Forward over reverse (``jax.jvp(jax.grad(f))``) through the vector field (ball solves with
    the recursive implicit JVP, waviness, loads) against central differences of the gradient,
    with respect to two waviness amplitudes and the 10 state components together."""
    model = bj.prepare(paper_spindle)
    rng = np.random.default_rng(0)
    x0 = jnp.asarray(np.concatenate([[1.0, 0.8], rng.normal(0, 0.3, 10)]))
    v = jnp.asarray(rng.normal(size=12))
    t = jnp.asarray(0.0013)
    grad = jax.jit(jax.grad(_vf_objective))
    hvp = jax.jit(
        lambda x, v, t, m: jax.jvp(lambda x_: jax.grad(_vf_objective)(x_, t, m), (x,), (v,))[1]
    )
    ad = np.asarray(hvp(x0, v, t, model))
    h = 1e-3
    fd = (np.asarray(grad(x0 + h * v, t, model)) - np.asarray(grad(x0 - h * v, t, model))) / (2 * h)
    rel = _rel(ad, fd)
    assert rel < TOL, f"H v: AD vs central differences of the gradient: {rel:.2e}"


@pytest.mark.slow
def test_simulate_hessian_vector_product(paper_spindle):
    """Through a fixed-step solve (a discrete map smooth in the amplitudes; an adaptive solve's
    step choices are not differentiated, so its second derivatives are only approximate: about
    0.6 % off here at rtol 1e-9)."""

    model = bj.prepare(paper_spindle)
    adjoint = diffrax.DirectAdjoint()  # forward mode over reverse needs a differentiable loop
    grad = jax.jit(jax.grad(lambda a: _ac_power(a, model, adjoint)))
    hvp = jax.jit(lambda a, v: jax.jvp(grad, (a,), (v,))[1])
    a0 = jnp.array([1.0, 0.8])
    v = jnp.array([0.6, -1.0])
    ad = np.asarray(hvp(a0, v))
    h = 2e-2
    fd = (np.asarray(grad(a0 + h * v)) - np.asarray(grad(a0 - h * v))) / (2 * h)
    rel = _rel(ad, fd)
    assert rel < TOL, f"H v: AD {ad} vs central differences of the gradient {fd} ({rel:.2e})"


_AMP = 0.1e-6


@pytest.mark.slow
def test_spectral_line_gradient_with_respect_to_speed_and_preload(paper_spindle):
    """d(second-order line)/d(speed, preload): through the operating point, the linearisation,
    the implicit Hessians and H(omega) at a frequency that moves with the speed (forward mode),
    against central differences of the whole chain."""
    damping = bj.modal_damping(paper_spindle, 0.02)
    rng = np.random.default_rng(0)
    left = bj.Waviness(
        16,
        inner_radial=bj.RaceWaviness((16,), jnp.asarray([_AMP]), jnp.asarray([0.4])),
        balls=bj.BallWaviness(
            (2,), jnp.full((16, 1), _AMP), jnp.asarray(rng.uniform(0, 6, (16, 1)))
        ),
    )
    first = bj.spectral_response(bj.prepare(paper_spindle, damping=damping), (left, None))
    i = [src[0] for src in first.sources].index("16f_i-16f_c+2f_b")

    def line(theta):
        sp = eqx.tree_at(lambda s: (s.speed, s.preload), paper_spindle, (theta[0], theta[1]))
        sm = bj.spectral_model(bj.prepare(sp, damping=damping, throw=False), throw=False)
        r = bj.spectral_response(sm, (left, None), check=False, throw=False)
        return jnp.real(r.q[i, 2] * jnp.exp(-1j * 0.3))

    th0 = jnp.asarray([float(paper_spindle.speed), float(paper_spindle.preload)])
    # One compiled program (about 2-4 minutes: third derivatives through nested implicit
    # solves) gives the value and the derivative along e; its value serves the differences.
    f = jax.jit(lambda th, e: jax.jvp(line, (th,), (e,)))
    want = jnp.real(first.q[i, 2] * jnp.exp(-1j * 0.3))
    for j, name in enumerate(("speed", "preload")):
        e = jnp.zeros(2).at[j].set(1.0)
        v, g = f(th0, e)
        assert_rel(float(v), float(want), 1e-9, "line")
        h = 1e-4 * float(th0[j])
        fd = (f(th0 + h * e, e)[0] - f(th0 - h * e, e)[0]) / (2 * h)
        assert_rel(float(g), float(fd), 1e-5, f"d line / d {name}")  # measured 2e-6, 3e-7
