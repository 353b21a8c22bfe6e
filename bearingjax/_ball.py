"""Quasi-static equilibrium of one ball under Hertz contact, centrifugal force and gyroscopic
moment (paper Eqs 9-20), vectorised over any batch of balls, differentiated implicitly.

Unknowns per ball are the ball-centre coordinates `(X_r, X_z)` measured from the outer
groove-curvature centre in the bearing's local (radial, axial) plane. The deflections follow
from the kinematic constraints (Eq 11),
`delta_o = |X| - l_o` and `delta_i = |Delta - X| - l_i`,
so the Newton iteration solves the two force-balance equations (Eq 12) in two unknowns,
which is the paper's four-unknown system with Eq 11 eliminated exactly.

Race control (Eq 20): outer-race control, `lambda_i = 0`, `lambda_o = 2`, and
`zeta = atan(d_m sin(alpha_o) / (d_m cos(alpha_o) + D))`, the paper's hypothesis and the
default. Inner-race control (`BallBearing(race_control="inner")`, not in the paper) is the
same rule at the other contact (Harris & Kotzalas, *Advanced Concepts of Bearing
Technology*, ch. 2; Jones 1960): `lambda_i = 2`, `lambda_o = 0` and
`zeta = atan(d_m sin(alpha_i) / (d_m cos(alpha_i) - D))`, the spin axis for which the ball
does not spin about the inner contact normal relative to the inner race; Eq 12 already holds
the `lambda_i` terms. `tests/test_race_control.py` checks both rules from the kinematics
(rolling without slip at both contacts, no spin at the controlling one).

Sign of the gyroscopic moment: `M_G = I_p omega_b omega_c sin(zeta)` (Eq 15) with the
*signed* ball speed of Eq 17 (negative for a rotating inner race), as in Harris & Kotzalas.
With this sign the friction at the outer contact opposes the gyroscopic spin and, together
with the centrifugal force, raises the inner contact angle and lowers the outer one, which is
what the paper reports (Section 3.2).

Solvers: the statics (`jacobian="exact"`) use Newton's method with the exact Jacobian and a
backtracking line search on the residual norm, iterated per ball to round-off; it converges
from `initial_guess` where plain Newton overshoots (light loads, where the start lies on
the open side of the inner contact). The vector field (`jacobian="corrected"`) uses a fixed
number of cheap steps from a linear prediction. `PressedInputs` poses the ball pressed
by a known inner force (the preload solve, `bearingjax._bearing.preload_solve`).

Derivatives: [`bearingjax.internal.solve_balls`][] is wrapped in a `custom_jvp` whose rule is the
implicit function theorem, `dX = -J^-1 (dr/dtheta) dtheta` (never the derivative of the iterations),
recursively (every order). [`bearingjax.internal.solve_balls_optimistix`][] is the reference route
through `optimistix.root_find` with `ImplicitAdjoint`; the tests compare them.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optimistix as optx

from ._custom_types import Array, Bool, Float

# Most iterations of the statics' damped Newton (a cap, not a cost: it stops per ball at
# round-off).
_MAX_STEPS = 64
_MAX_HALVINGS = 40  # line-search step halvings per iteration
_ARMIJO = 1e-4  # sufficient decrease of |r|^2: |r(u - t d)|^2 <= (1 - 1e-4 t) |r(u)|^2
_STEP_TOLERANCE = 1e-13  # full Newton step (units of A) that ends the iteration
_POLISH_RESIDUAL = 1e-10  # predicted scaled residual after the fixed steps (0.1 x tolerance)
# Residuals are divided by a force scale and the unknowns by the groove-centre distance A,
# so the convergence tolerance below is relative: 1e-9 of ~1 kN and of ~1 mm.
_TOLERANCE = 1e-9
_REGULARISATION = 1e-12  # keeps J invertible for a ball with no contact at all


class BallContext(eqx.Module):
    """Per-bearing constants of the ball equilibrium (SI). Fields are JAX scalars.

    `inner_speed`, `outer_speed` are the race speeds (rad/s) in the stationary frame.
    `centrifugal` / `gyroscopic` switch F_c (Eq 14) and M_G (Eq 15) on or off (static).
    """

    ball_diameter: Array
    outer_groove_centre_radius: Array  # R_o, for d_m = 2 (R_o + X_r) (Eq 18)
    inner_hertz_constant: Array
    outer_hertz_constant: Array
    ball_mass: Array
    ball_polar_inertia: Array
    length_scale: Array  # A = r_i + r_o - D
    inner_speed: Array
    outer_speed: Array
    centrifugal: bool = eqx.field(static=True, default=True)
    gyroscopic: bool = eqx.field(static=True, default=True)
    race_control: str = eqx.field(static=True, default="outer")

    def __check_init__(self):
        for name in ("centrifugal", "gyroscopic"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise ValueError(f"{name} must be True or False, got {getattr(self, name)!r}")
        check_race_control(self.race_control)

    @property
    def force_scale(self):
        # Load of a contact compressed by 1% of A: ~1 kN for the paper's bearing.
        return self.inner_hertz_constant * (0.01 * self.length_scale) ** 1.5


class BallInputs(eqx.Module):
    """Per-ball geometry of one instant (arrays of one shape, e.g. `(balls,)`).

    - `delta_r`, `delta_z`: radial and axial distance (m) from the outer to the inner
      groove-curvature centre in the bearing's local frame (Eq 10).
    - `inner_offset`, `outer_offset`: `l_i`, `l_o` (m) including ball waviness and oversize
      (Eq 9).
    """

    delta_r: Array
    delta_z: Array
    inner_offset: Array
    outer_offset: Array


class PressedInputs(eqx.Module):
    """A ball pressed by a *given* axial load through the inner race (used by the preload
    solve, where the load per ball is known): inner contact angle as `cos`/`sin`, the axial
    load `P / Z` (N) that the ball takes from the inner ring, and `l_o` (m). The inner contact
    force follows from the inner ring's axial balance, `f_i sin(alpha_i) - lambda_i (M_G / D)
    cos(alpha_i) = P / Z` (Eq 21's `F_z` per ball; `f_i = P / (Z sin(alpha_i))` under
    outer-race control). The unknowns are the same ball-centre coordinates; the inner race is
    wherever this force puts it."""

    cos_inner: Array
    sin_inner: Array
    axial_load: Array
    outer_offset: Array


class BallState(eqx.Module):
    """Everything about each ball at equilibrium (SI; angles in rad, speeds in rad/s)."""

    x_r: Array
    x_z: Array
    inner_deflection: Array
    outer_deflection: Array
    cos_inner: Array  # cos(alpha_i), Eq 19
    sin_inner: Array
    cos_outer: Array
    sin_outer: Array
    inner_force: Array
    outer_force: Array
    centrifugal_force: Array
    gyroscopic_moment: Array
    cos_zeta: Array
    sin_zeta: Array
    cage_speed: Array
    ball_speed: Array  # signed (Eq 17)
    pitch_diameter: Array
    residual: Array  # (..., 2), force balance in N
    converged: Bool[Array, "..."]

    @property
    def inner_contact_angle(self):
        """`alpha_i` (rad), Eq 19."""
        return jnp.arctan2(self.sin_inner, self.cos_inner)

    @property
    def outer_contact_angle(self):
        """`alpha_o` (rad), Eq 19."""
        return jnp.arctan2(self.sin_outer, self.cos_outer)

    @property
    def zeta(self):
        """Spin-axis angle `zeta` (rad), Eq 20."""
        return jnp.arctan2(self.sin_zeta, self.cos_zeta)

    @property
    def loaded(self):
        """True where the ball touches both races."""
        return (self.inner_deflection > 0) & (self.outer_deflection > 0)


def _pos15(d):
    """`max(d, 0)^1.5` with finite value and gradient everywhere (double where)."""
    positive = d > 0
    safe = jnp.where(positive, d, 1.0)
    return jnp.where(positive, safe * jnp.sqrt(safe), 0.0)


def _ball_physics(x_r, x_z, inp: BallInputs, ctx: BallContext):
    """Contact angles, forces, kinematics and force-balance residual (Eqs 11-20)."""
    d = ctx.ball_diameter
    # Eq 11 / Eq 19: outer contact from the outer groove centre to the ball centre.
    lo_len = jnp.sqrt(x_r**2 + x_z**2)
    inv_lo = 1.0 / lo_len
    cos_o, sin_o = x_r * inv_lo, x_z * inv_lo
    delta_o = lo_len - inp.outer_offset
    pressed = isinstance(inp, PressedInputs)
    if pressed:
        # The inner contact angle is given; its force follows from the axial load below.
        cos_i, sin_i = inp.cos_inner, inp.sin_inner
        li_len = jnp.ones_like(x_r)
    else:
        # Inner contact from the ball centre to the inner groove centre.
        vr, vz = inp.delta_r - x_r, inp.delta_z - x_z
        li_len = jnp.sqrt(vr**2 + vz**2)
        inv_li = 1.0 / li_len
        cos_i, sin_i = vr * inv_li, vz * inv_li
        delta_i = li_len - inp.inner_offset
        f_i = ctx.inner_hertz_constant * _pos15(delta_i)  # Eq 13
    f_o = ctx.outer_hertz_constant * _pos15(delta_o)
    # Eq 18: d_m = d_m' + 2 X_r - 2 l_o cos(alpha_0) = 2 (R_o + X_r).
    dm = 2.0 * (ctx.outer_groove_centre_radius + x_r)
    # Eq 20 (outer-race control): tan(zeta) = d_m sin(alpha_o) / (d_m cos(alpha_o) + D);
    # inner-race control: tan(zeta) = d_m sin(alpha_i) / (d_m cos(alpha_i) - D). The cosine
    # and sine are algebraic, so the Newton loop has no transcendental calls.
    if ctx.race_control == "outer":
        zn, zd = dm * sin_o, dm * cos_o + d
    else:
        zn, zd = dm * sin_i, dm * cos_i - d
    inv_zr = 1.0 / jnp.sqrt(zn * zn + zd * zd)
    cz, sz = zd * inv_zr, zn * inv_zr
    cos_iz = cos_i * cz + sin_i * sz  # cos(alpha_i - zeta)
    cos_oz = cos_o * cz + sin_o * sz
    inner_lever = dm - d * cos_i
    outer_lever = dm + d * cos_o
    ratio = (outer_lever / inner_lever) * (cos_iz / cos_oz)
    wc = (ctx.inner_speed + ctx.outer_speed * ratio) / (1.0 + ratio)  # Eq 16
    wb = (ctx.outer_speed - ctx.inner_speed) / (
        d * (cos_iz / inner_lever + cos_oz / outer_lever)
    )  # Eq 17
    fc = 0.5 * ctx.ball_mass * dm * wc**2 if ctx.centrifugal else jnp.zeros_like(x_r)  # Eq 14
    mg = ctx.ball_polar_inertia * wb * wc * sz if ctx.gyroscopic else jnp.zeros_like(x_r)  # Eq 15
    # Eq 20: lambda = 2 at the controlling contact, 0 at the other.
    friction = 2.0 * mg / d
    if pressed:
        # f_i sin(alpha_i) - lambda_i (M_G / D) cos(alpha_i) = P / Z (the inner ring's balance).
        if ctx.race_control == "inner":
            f_i = (inp.axial_load + friction * cos_i) / sin_i
        else:
            f_i = inp.axial_load / sin_i
        delta_i = (f_i / ctx.inner_hertz_constant) ** (2.0 / 3.0)
    # Eq 12.
    if ctx.race_control == "outer":
        r_z = f_i * sin_i - f_o * sin_o + friction * cos_o
        r_r = f_i * cos_i - f_o * cos_o - friction * sin_o + fc
    else:
        r_z = f_i * sin_i - f_o * sin_o - friction * cos_i
        r_r = f_i * cos_i - f_o * cos_o + friction * sin_i + fc
    extras = dict(
        inner_length=li_len,
        outer_length=lo_len,
        inner_deflection=delta_i,
        outer_deflection=delta_o,
        cos_i=cos_i,
        sin_i=sin_i,
        cos_o=cos_o,
        sin_o=sin_o,
        inner_force=f_i,
        outer_force=f_o,
        centrifugal_force=fc,
        gyroscopic_moment=mg,
        cos_zeta=cz,
        sin_zeta=sz,
        cage_speed=wc,
        ball_speed=wb,
        pitch_diameter=dm,
    )
    return r_r, r_z, extras


def _scaled_residual(u_r, u_z, inp, ctx):
    a = ctx.length_scale
    r_r, r_z, _ = _ball_physics(u_r * a, u_z * a, inp, ctx)
    s = 1.0 / ctx.force_scale
    return r_r * s, r_z * s


def _jacobian(u_r, u_z, inp, ctx):
    """Per-ball 2x2 Jacobian of the scaled residual by two forward-mode passes."""
    one, zero = jnp.ones_like(u_r), jnp.zeros_like(u_r)
    f = lambda ur, uz: _scaled_residual(ur, uz, inp, ctx)  # noqa: E731
    (r_r, r_z), (j_rr, j_zr) = jax.jvp(f, (u_r, u_z), (one, zero))
    _, (j_rz, j_zz) = jax.jvp(f, (u_r, u_z), (zero, one))
    eps = _REGULARISATION
    return (r_r, r_z), (j_rr + eps, j_rz, j_zr, j_zz + eps)


def _contact_jacobian(u_r, u_z, inp, ctx):
    """Residual and the analytic Jacobian of its Hertz-contact part (scaled units).

    `dF/dX = -sum_c [k_c n_c n_c^T + (f_c / L_c)(I - n_c n_c^T)]` over the two contacts, with
    `k = 1.5 K delta^0.5`; the dependence of F_c and M_G on the ball position (about 1e-3 of
    the contact stiffness for the paper's bearing) is left out, so Newton with it converges
    linearly at that rate after the quadratic phase. One residual evaluation per step instead
    of three; the implicit derivative rule still uses the exact Jacobian.
    """
    a = ctx.length_scale
    r_r, r_z, e = _ball_physics(u_r * a, u_z * a, inp, ctx)
    s = 1.0 / ctx.force_scale

    def contact(k_hertz, delta, f, length, c, sn):
        pos = delta > 0
        safe = jnp.where(pos, delta, 1.0)
        k = jnp.where(pos, 1.5 * k_hertz * jnp.sqrt(safe), 0.0)
        t = f / length
        return k * c * c + t * sn * sn, (k - t) * c * sn, k * sn * sn + t * c * c

    i_rr, i_rz, i_zz = contact(
        ctx.inner_hertz_constant,
        e["inner_deflection"],
        e["inner_force"],
        e["inner_length"],
        e["cos_i"],
        e["sin_i"],
    )
    o_rr, o_rz, o_zz = contact(
        ctx.outer_hertz_constant,
        e["outer_deflection"],
        e["outer_force"],
        e["outer_length"],
        e["cos_o"],
        e["sin_o"],
    )
    sa = -s * a
    eps = _REGULARISATION
    return (r_r * s, r_z * s), (
        sa * (i_rr + o_rr) + eps,
        sa * (i_rz + o_rz),
        sa * (i_rz + o_rz),
        sa * (i_zz + o_zz) + eps,
    )


def _solve2(j, b_r, b_z):
    j_rr, j_rz, j_zr, j_zz = j
    inv_det = 1.0 / (j_rr * j_zz - j_rz * j_zr)
    return (j_zz * b_r - j_rz * b_z) * inv_det, (j_rr * b_z - j_zr * b_r) * inv_det


def initial_guess(inp: BallInputs, ctx: BallContext):
    """Ball centre on the line of the groove centres, sharing the overlap by Hertz stiffness.

    With centrifugal force, the outer deflection is at least that which carries F_c alone,
    so that Newton starts on the loaded side of a lost inner contact.
    """
    if isinstance(inp, PressedInputs):
        # Outer contact along the resultant of the inner force (without friction) and F_c
        # (at the rigid cage speed), deflected by its magnitude.
        wc0 = 0.5 * (ctx.inner_speed + ctx.outer_speed)
        fc0 = 0.5 * ctx.ball_mass * 2.0 * ctx.outer_groove_centre_radius * wc0**2
        fc0 = fc0 if ctx.centrifugal else 0.0 * fc0
        f_in = inp.axial_load / inp.sin_inner
        f_r, f_z = f_in * inp.cos_inner + fc0, f_in * inp.sin_inner
        f = jnp.sqrt(f_r**2 + f_z**2)
        length = inp.outer_offset + (f / ctx.outer_hertz_constant) ** (2.0 / 3.0)
        return length * f_r / f, length * f_z / f
    dist = jnp.sqrt(inp.delta_r**2 + inp.delta_z**2)
    overlap = jnp.maximum(dist - inp.inner_offset - inp.outer_offset, 0.0)
    share = 1.0 / (1.0 + (ctx.outer_hertz_constant / ctx.inner_hertz_constant) ** (2.0 / 3.0))
    delta_o = overlap * share
    if ctx.centrifugal:
        wc0 = 0.5 * (ctx.inner_speed + ctx.outer_speed)
        fc0 = 0.5 * ctx.ball_mass * 2.0 * ctx.outer_groove_centre_radius * wc0**2
        delta_o = jnp.maximum(delta_o, (fc0 / ctx.outer_hertz_constant) ** (2.0 / 3.0))
    scale = (inp.outer_offset + delta_o) / dist
    return inp.delta_r * scale, inp.delta_z * scale


def _corrected_newton(u, inp: BallInputs, ctx: BallContext, steps: int, unroll: bool, correction):
    """Fixed-cost Newton for the vector field: the analytic contact Jacobian plus a constant
    `correction`, `steps` iterations from a good (linear) guess.

    Where the guess is far off (waviness of several um against a light preload) those steps do
    not converge; the balls whose residual before the last step was not yet below
    `_POLISH_RESIDUAL` then continue with the globalised Newton of the statics. That loop
    runs no iteration when every ball has converged, so the usual cost is unchanged (under
    `vmap` it runs while any member needs it)."""

    def step(_, c):
        u, _, r_prev = c
        (r_r, r_z), j = _contact_jacobian(u[0], u[1], inp, ctx)
        j = tuple(a + b for a, b in zip(j, correction))
        d_r, d_z = _solve2(j, r_r, r_z)
        return (u[0] - d_r, u[1] - d_z), r_prev, jnp.maximum(jnp.abs(r_r), jnp.abs(r_z))

    # A rolled loop keeps compile times short; unrolling gains little at run time.
    r0 = jnp.full(jnp.shape(u[0]), jnp.inf)
    u0 = u
    u, r_prev, r_last = jax.lax.fori_loop(0, steps, step, (u, r0, r0), unroll=unroll)
    # Convergence is linear near the root: the last two residuals give the rate, and rate x
    # the residual before the last step predicts the residual after it. Balls predicted above
    # the tolerance are polished; those that had not come near (the fixed steps may diverge
    # from a poor guess) restart from the guess.
    rate = jnp.minimum(r_last / jnp.where(r_prev > 0, r_prev, 1.0), 1.0)
    need = ~(rate * r_last < _POLISH_RESIDUAL)
    restart = ~(r_last < 1e-3)

    def polish(u):
        # Only a ball that is polished restarts: one that needs nothing keeps its value when it
        # comes here because another ball (or, under vmap, another member) needs polishing.
        r = restart & need
        u = (jnp.where(r, u0[0], u[0]), jnp.where(r, u0[1], u[1]))
        return _damped_newton(u, inp, ctx, _MAX_STEPS, active=need)

    # Behind a cond: the tail costs ~8 us per RHS even when its loop runs no iteration
    # (measured, case 1, 3 steps: 18.8 -> 10.3 us without it). Under vmap the cond becomes a
    # select and the tail runs (zero iterations where no member needs it), as before.
    return jax.lax.cond(jnp.any(need), polish, lambda u: u, u)


def _damped_newton(u, inp: BallInputs, ctx: BallContext, max_steps: int, active=None):
    """Globalised Newton for the statics: exact Jacobian, backtracking line search on the
    squared residual norm (Armijo), iterated per ball until the full Newton step is below
    `_STEP_TOLERANCE` (round-off) or `max_steps` is reached.

    Plain Newton from the initial guess overshoots where a light load puts the start on the
    open side of the inner contact (the Jacobian then holds the outer contact only, and the
    first step lands ~1e3 force scales away); the line search halves such steps until the
    residual falls, after which Newton converges quadratically.
    """
    shape = jnp.shape(u[0])

    def sq(r_r, r_z):
        f = r_r * r_r + r_z * r_z
        return jnp.where(jnp.isfinite(f), f, jnp.inf)

    def cond(c):
        i, _, _, active = c
        return (i < max_steps) & jnp.any(active)

    def body(c):
        i, u_r, u_z, active = c
        (r_r, r_z), j = _jacobian(u_r, u_z, inp, ctx)
        d_r, d_z = _solve2(j, r_r, r_z)
        f0 = sq(r_r, r_z)

        def trial(t):
            return sq(*_scaled_residual(u_r - t * d_r, u_z - t * d_z, inp, ctx))

        def accept(t, f):
            return (f <= (1.0 - _ARMIJO * t) * f0) | ~active | (f0 == 0.0)

        t = jnp.ones(shape)
        ok = accept(t, trial(t))

        def bt_cond(b):
            k, _, ok = b
            return (k < _MAX_HALVINGS) & jnp.any(~ok)

        def bt_body(b):
            k, t, ok = b
            t = jnp.where(ok, t, 0.5 * t)
            return k + 1, t, ok | accept(t, trial(t))

        _, t, _ = jax.lax.while_loop(bt_cond, bt_body, (0, t, ok))
        t = jnp.where(active, t, 0.0)
        step_r, step_z = t * d_r, t * d_z
        small = (t == 1.0) & (jnp.maximum(jnp.abs(step_r), jnp.abs(step_z)) < _STEP_TOLERANCE)
        stuck = ~jnp.isfinite(step_r + step_z)
        step_r = jnp.where(stuck, 0.0, step_r)
        step_z = jnp.where(stuck, 0.0, step_z)
        return i + 1, u_r - step_r, u_z - step_z, active & ~small & ~stuck

    active = jnp.ones(shape, bool) if active is None else active
    init = (0, u[0], u[1], active)
    _, u_r, u_z, _ = jax.lax.while_loop(cond, body, init)
    return u_r, u_z


def _newton(
    inp: BallInputs, ctx: BallContext, steps: int, guess, unroll: bool, jacobian: str, correction
):
    a = ctx.length_scale
    x_r, x_z = initial_guess(inp, ctx) if guess is None else guess
    u = (x_r / a, x_z / a)
    if jacobian == "corrected":
        return _corrected_newton(u, inp, ctx, steps, unroll, correction)
    return _damped_newton(u, inp, ctx, steps)


@eqx.filter_custom_jvp
def _solve_scaled(
    inp: BallInputs, ctx: BallContext, guess, correction, *, steps: int, unroll: bool, jacobian: str
):
    return _newton(inp, ctx, steps, guess, unroll, jacobian, correction)


@_solve_scaled.def_jvp
def _solve_scaled_jvp(primals, tangents, *, steps, unroll, jacobian):
    inp, ctx, guess, correction = primals
    t_inp, t_ctx, _, _ = tangents  # the guess and the iteration matrix do not move the solution
    # Calling the custom-JVP function itself (not `_newton`) makes higher derivatives (e.g.
    # d stiffness / d geometry) use this rule recursively instead of the iterations.
    u_r, u_z = _solve_scaled(
        inp, ctx, guess, correction, steps=steps, unroll=unroll, jacobian=jacobian
    )
    # Implicit function theorem: J du = -(dr/dtheta) dtheta at the solution.
    _, j = _jacobian(u_r, u_z, inp, ctx)

    def resid(inp_, ctx_):
        return _scaled_residual(u_r, u_z, inp_, ctx_)

    _, (dr_r, dr_z) = eqx.filter_jvp(resid, (inp, ctx), (t_inp, t_ctx))
    du_r, du_z = _solve2(j, dr_r, dr_z)
    return (u_r, u_z), (-du_r, -du_z)


def ball_state(x_r, x_z, inp: BallInputs, ctx: BallContext) -> BallState:
    """All the per-ball quantities at a given ball-centre position."""
    r_r, r_z, e = _ball_physics(x_r, x_z, inp, ctx)
    tol = _TOLERANCE * ctx.force_scale
    converged = (jnp.abs(r_r) < tol) & (jnp.abs(r_z) < tol) & jnp.isfinite(r_r) & jnp.isfinite(r_z)
    return BallState(
        x_r=x_r,
        x_z=x_z,
        inner_deflection=e["inner_deflection"],
        outer_deflection=e["outer_deflection"],
        cos_inner=e["cos_i"],
        sin_inner=e["sin_i"],
        cos_outer=e["cos_o"],
        sin_outer=e["sin_o"],
        inner_force=e["inner_force"],
        outer_force=e["outer_force"],
        centrifugal_force=e["centrifugal_force"],
        gyroscopic_moment=e["gyroscopic_moment"],
        cos_zeta=e["cos_zeta"],
        sin_zeta=e["sin_zeta"],
        cage_speed=e["cage_speed"],
        ball_speed=e["ball_speed"],
        pitch_diameter=e["pitch_diameter"],
        residual=jnp.stack([r_r, r_z], axis=-1),
        converged=converged,
    )


def solve_balls(
    inp: BallInputs,
    ctx: BallContext,
    steps: int | None = None,
    guess=None,
    unroll: bool = False,
    jacobian: str = "exact",
    correction=None,
) -> BallState:
    """Equilibrium of every ball (Eqs 11-20) by Newton iteration with implicit derivatives.

    **Arguments:**

    - `inp`: [`bearingjax.internal.BallInputs`][], arrays of any common shape (one entry per ball).
    - `ctx`: [`bearingjax.internal.BallContext`][] of the bearing.
    - `steps`: with `jacobian="exact"` the most iterations (default 64; each ball stops at
      round-off); with `"corrected"` the fixed number of iterations
      (required).
    - `guess`: optional `(x_r, x_z)` starting point (m), e.g. a linear prediction from a
      nearby equilibrium. It does not affect derivatives. Default: `initial_guess`.
    - `unroll`: unroll the fixed `"corrected"` loop (faster at run time, slower to compile).
    - `jacobian`: `"exact"` (the statics): Newton with the forward-mode Jacobian of the full
      residual and a backtracking line search on the residual norm, so that it converges from
      any start that `initial_guess` gives; or `"corrected"` (the vector field): the
      analytic Hertz-contact Jacobian plus a constant `correction` (4 arrays: the rest of the
      Jacobian at a nearby equilibrium, see `jacobian_correction`), a fixed `steps`
      iterations from a good `guess`, ~1 residual per step, no line search. Derivatives are
      the same whichever is used.

    **Returns:** [`bearingjax.internal.BallState`][]. `converged` is False where the force balance
    was not met to 1e-9 of the force scale; top-level functions turn it into a result code.
    Derivatives with respect to `inp` and `ctx` come from the implicit function theorem (every
    order).
    """
    if jacobian not in ("exact", "corrected"):
        raise ValueError(f"jacobian must be 'exact' or 'corrected', got {jacobian!r}")
    if (jacobian == "corrected") != (correction is not None):
        raise ValueError("correction is needed with, and only with, jacobian='corrected'")
    if jacobian == "corrected" and steps is None:
        raise ValueError("steps (a fixed iteration count) is needed with jacobian='corrected'")
    steps = _MAX_STEPS if steps is None else int(steps)
    if guess is not None:
        guess = jax.tree_util.tree_map(jax.lax.stop_gradient, guess)
    if correction is not None:
        correction = tuple(jax.lax.stop_gradient(c) for c in correction)
    u_r, u_z = _solve_scaled(
        inp, ctx, guess, correction, steps=steps, unroll=bool(unroll), jacobian=jacobian
    )
    a = ctx.length_scale
    return ball_state(u_r * a, u_z * a, inp, ctx)


def jacobian_correction(x_r, x_z, inp: BallInputs, ctx: BallContext):
    """`J_exact - J_contact` (scaled units, 4 arrays) at ball positions `x_r`, `x_z` (m): the
    part of the Newton matrix due to F_c, M_G and the kinematics, for `jacobian="corrected"`."""
    a = ctx.length_scale
    _, je = _jacobian(x_r / a, x_z / a, inp, ctx)
    _, jc = _contact_jacobian(x_r / a, x_z / a, inp, ctx)
    return tuple(e - c for e, c in zip(je, jc))


def solve_balls_optimistix(inp: BallInputs, ctx: BallContext) -> BallState:
    """Reference route: `optimistix.root_find` (Newton, `ImplicitAdjoint`) per ball.

    Same equations and result as [`bearingjax.internal.solve_balls`][]; 3-4x slower than the statics
    path and ~15x slower than the vector-field path (see `experiments/benchmark_equilibrium.py`).
    """
    shape = inp.delta_r.shape
    flat = jax.tree_util.tree_map(lambda x: jnp.reshape(x, (-1,)), inp)

    def fn(u, args):
        i, c = args
        r_r, r_z = _scaled_residual(u[0], u[1], i, c)
        return jnp.stack([r_r, r_z])

    def one(i):
        x_r, x_z = initial_guess(i, ctx)
        u0 = jnp.stack([x_r, x_z]) / ctx.length_scale
        sol = optx.root_find(
            fn,
            optx.Newton(rtol=1e-13, atol=1e-13),
            u0,
            args=(i, ctx),
            adjoint=optx.ImplicitAdjoint(),
            throw=False,
            max_steps=64,
        )
        return sol.value

    u = jax.vmap(one)(flat)
    a = ctx.length_scale
    x_r = jnp.reshape(u[:, 0] * a, shape)
    x_z = jnp.reshape(u[:, 1] * a, shape)
    return ball_state(x_r, x_z, inp, ctx)


RACE_CONTROLS = ("outer", "inner")


def check_race_control(race_control) -> str:
    """Refuse a `race_control` other than `"outer"` (the paper's) or `"inner"`, by name."""
    if not isinstance(race_control, str) or race_control not in RACE_CONTROLS:
        raise ValueError(
            f"race_control must be 'outer' (the paper's outer-race control) or 'inner', "
            f"got {race_control!r}"
        )
    return race_control


def context_from_bearing(bearing, inner_speed, outer_speed, centrifugal=True, gyroscopic=True):
    """[`bearingjax.internal.BallContext`][] of a [`bearingjax.BallBearing`][] at given race speeds
    (rad/s); the race control is the bearing's."""
    f = lambda x: jnp.asarray(x, dtype=float)  # noqa: E731
    return BallContext(
        ball_diameter=f(bearing.ball_diameter),
        outer_groove_centre_radius=f(bearing.outer_groove_centre_radius),
        inner_hertz_constant=f(bearing.inner_hertz_constant),
        outer_hertz_constant=f(bearing.outer_hertz_constant),
        ball_mass=f(bearing.ball_mass),
        ball_polar_inertia=f(bearing.ball_polar_inertia),
        length_scale=f(bearing.curvature_centre_distance),
        inner_speed=f(inner_speed),
        outer_speed=f(outer_speed),
        centrifugal=centrifugal,
        gyroscopic=gyroscopic,
        race_control=bearing.race_control,
    )


__all__ = [
    "BallContext",
    "BallInputs",
    "PressedInputs",
    "BallState",
    "Float",
    "context_from_bearing",
    "solve_balls",
    "solve_balls_optimistix",
]
