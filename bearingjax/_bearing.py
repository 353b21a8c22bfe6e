"""One bearing on the rotor: groove-centre distances (Eq 10), ball equilibrium, and the forces
and moments on the rotor (Eqs 21-22); the preload offset as an implicit function.

Frames. The rotor frame has its origin at the rotor's mass centre, `z` along the shaft.
Each bearing sits at axial position `z_k` with a contact-angle sign `s_k = +-1`: in the
bearing's *local* frame the axial coordinate is `s_k z`, so that every bearing has positive
contact angles locally. `s_k` encodes the arrangement (see [`bearingjax.Spindle`][]).

Rotor displacement `q = (x, y, z, theta_x, theta_y)` (m, rad). Small rotations, as Eq 10.
"""

import math

import equinox as eqx
import jax
import jax.numpy as jnp

from ._ball import BallInputs, BallState, PressedInputs, context_from_bearing, solve_balls
from ._custom_types import Array
from ._geometry import BallBearing
from ._implicit import scalar_root
from ._results import RESULTS, first_failure, is_successful, raise_if_failed


class ContactPerturbation(eqx.Module):
    """Waviness and oversize seen by each ball at one instant (m), arrays `(balls,)`.

    Signs follow Eq 10: each race's waviness `(p, q)` displaces that race's groove-curvature
    centre along the bearing's local `+r` (outward) and `+z` axes, so the groove-centre
    distance changes by `p_i - p_o` radially and `q_i - q_o` axially. Positive inner
    waviness therefore compresses the balls more; positive outer waviness (the outer groove
    centre moving outward, or along `+z` towards the inner one) compresses them less.
    `ball_inner`/`ball_outer` are the ball waviness `w_ij`, `w_oj` at the two contacts
    and `oversize` the `h_j` of Eq 9.
    """

    inner_radial: Array = 0.0
    outer_radial: Array = 0.0
    inner_axial: Array = 0.0
    outer_axial: Array = 0.0
    ball_inner: Array = 0.0
    ball_outer: Array = 0.0
    oversize: Array = 0.0


def _rigid_motion(q, radius, axial, cos_psi, sin_psi):
    """Radial and axial displacement of a ring point (radius, axial) at azimuth psi (Eq 10)."""
    # Written as u = G q with G of shape (balls, 5): picking q's components one by one makes
    # reverse mode build a large update-slice kernel (measured 2x slower gradients).
    zero, one = jnp.zeros_like(cos_psi), jnp.ones_like(cos_psi)
    axial = jnp.broadcast_to(axial, jnp.shape(cos_psi))
    radius = jnp.broadcast_to(radius, jnp.shape(cos_psi))
    g_r = jnp.stack([cos_psi, sin_psi, zero, -axial * sin_psi, axial * cos_psi], axis=-1)
    g_z = jnp.stack([zero, zero, one, radius * sin_psi, -radius * cos_psi], axis=-1)
    # Multiply-and-reduce rather than a dot: XLA:CPU fuses it with the stack (a dot is a
    # library call of its own on these (balls, 5) shapes).
    return (g_r * q).sum(axis=-1), (g_z * q).sum(axis=-1)


def ball_inputs(
    bearing: BallBearing,
    q: Array,
    cos_psi: Array,
    sin_psi: Array,
    position: Array,
    sign: float,
    axial_offset: Array,
    perturbation: ContactPerturbation = ContactPerturbation(),
    rotating: str = "inner",
) -> BallInputs:
    """Groove-centre distances of every ball, Eq 10, with waviness, in the local frame.

    **Arguments:**

    - `q`: rotor displacement `(x, y, z, theta_x, theta_y)`, shape `(5,)` (m, rad).
    - `cos_psi`, `sin_psi`: ball azimuths, shape `(balls,)`.
    - `position`: the bearing's axial position `z_k` (m) from the mass centre.
    - `sign`: contact-angle sign `s_k` (+1 or -1).
    - `axial_offset`: preload compression `e_k` (m) added to `A sin(alpha_0)`.
    - `perturbation`: [`bearingjax.internal.ContactPerturbation`][] (race waviness Eqs 1-4, ball
      waviness Eqs 5-6, oversize).
    - `rotating`: `"inner"` (the rotor carries the inner rings, the paper's case) or
      `"outer"` (the rotor carries the outer rings).
    """
    p = perturbation
    big_a = bearing.curvature_centre_distance
    a0 = bearing.free_contact_angle
    dz0 = big_a * jnp.sin(a0) + axial_offset
    r_i = bearing.inner_groove_centre_radius + p.inner_radial
    r_o = bearing.outer_groove_centre_radius + p.outer_radial
    # Global axial positions of the groove centres (bearing centred at z_k). Eq 10: the race
    # waviness (p, q) displaces each groove centre along the local +r and +z axes, so both
    # races enter the distance as differences, p_i - p_o and q_i - q_o.
    a_i = position + sign * (0.5 * dz0 + p.inner_axial)
    a_o = position - sign * (0.5 * dz0 - p.outer_axial)
    if rotating == "inner":
        u_r, u_z = _rigid_motion(q, r_i, a_i, cos_psi, sin_psi)
    elif rotating == "outer":
        u_r, u_z = _rigid_motion(q, r_o, a_o, cos_psi, sin_psi)
        u_r, u_z = -u_r, -u_z
    else:
        raise ValueError(f"rotating must be 'inner' or 'outer', got {rotating!r}")
    delta_r = (r_i - r_o) + u_r
    delta_z = dz0 + p.inner_axial - p.outer_axial + sign * u_z
    d_eff = bearing.ball_diameter + p.oversize
    l_i = bearing.inner_groove_radius - 0.5 * d_eff - p.ball_inner
    l_o = bearing.outer_groove_radius - 0.5 * d_eff - p.ball_outer
    shape = jnp.shape(cos_psi)
    b = lambda v: jnp.broadcast_to(v, shape)  # noqa: E731
    return BallInputs(b(delta_r), b(delta_z), b(l_i), b(l_o))


def rotor_load(
    bearing: BallBearing,
    balls: BallState,
    cos_psi: Array,
    sin_psi: Array,
    position: Array,
    sign: float,
    axial_offset: Array,
    rotating: str = "inner",
) -> Array:
    """Force and moment of one bearing *on the rotor*, `(F_x, F_y, F_z, M_x, M_y)` (N, N m).

    Eq 21 gives the load that the rotor exerts on the balls (its equations of motion read
    `m x'' + F_x = 0`); this function returns the opposite, the load on the rotor, so that
    `m x'' = F_x`. The normal contact force acts through the groove-curvature centre; the
    race-control friction `lambda M_G / D` acts at the contact point (the `e_ij` terms of
    Eq 22). With inner-race rotation and outer-race control (`lambda_i = 0`) the friction
    term vanishes, as in the paper; it acts on the rotor where the rotor's ring is the
    controlling one (`bearing.race_control == rotating`).
    """
    big_a = bearing.curvature_centre_distance
    dz0 = big_a * jnp.sin(bearing.free_contact_angle) + axial_offset
    d = bearing.ball_diameter
    ci, si = balls.cos_inner, balls.sin_inner
    co, so = balls.cos_outer, balls.sin_outer
    friction = 2.0 * balls.gyroscopic_moment / d  # lambda M_G / D at the controlling contact
    if rotating == "inner":
        # Force of the balls on the inner ring, local (r, z): -f_i (cos, sin), and under
        # inner-race control the friction -(2 M_G / D)(sin, -cos).
        fr, fz = -balls.inner_force * ci, -balls.inner_force * si
        rad = bearing.inner_groove_centre_radius
        ax = position + sign * 0.5 * dz0
        fr_f, fz_f = -friction * si, friction * ci
        # Inner contact point: ball centre - D/2 (cos, sin) (the inner groove centre lies
        # beyond the ball centre, on the far side from the inner raceway).
        rad_c = bearing.outer_groove_centre_radius + balls.x_r - 0.5 * d * ci
        ax_c = position - sign * 0.5 * dz0 + sign * (balls.x_z - 0.5 * d * si)
    else:
        # Force of the balls on the outer ring: f_o (cos, sin), and under outer-race control
        # the friction (2 M_G / D)(sin, -cos).
        fr, fz = balls.outer_force * co, balls.outer_force * so
        fr_f, fz_f = friction * so, -friction * co
        rad = bearing.outer_groove_centre_radius
        ax = position - sign * 0.5 * dz0
        # Outer contact point: ball centre + D/2 (cos, sin).
        rad_c = rad + balls.x_r + 0.5 * d * co
        ax_c = ax + sign * (balls.x_z + 0.5 * d * so)

    def load(fr, fz, rad, ax):
        fx, fy, fzg = fr * cos_psi, fr * sin_psi, sign * fz
        # r x F with r = (rad cos psi, rad sin psi, ax).
        mx = rad * sin_psi * fzg - ax * fy
        my = ax * fx - rad * cos_psi * fzg
        return jnp.stack([fx, fy, fzg, mx, my], axis=-1)

    # One (balls, 5) array and one reduction instead of five: XLA:CPU pays per kernel.
    per_ball = load(fr, fz, rad, ax)
    if bearing.race_control == rotating:  # lambda = 0 on the rotor's ring otherwise
        per_ball = per_ball + load(fr_f, fz_f, rad_c, ax_c)
    return jnp.reshape(per_ball, (-1, 5)).sum(axis=0)


def race_speeds(speed, rotating: str):
    """(inner, outer) race speeds (rad/s) for a rotor speed and the rotating race."""
    if rotating == "inner":
        return speed, 0.0 * speed
    if rotating == "outer":
        return 0.0 * speed, speed
    raise ValueError(f"rotating must be 'inner' or 'outer', got {rotating!r}")


def centred_balls(
    bearing: BallBearing,
    speed,
    axial_offset,
    rotating: str = "inner",
    centrifugal: bool = True,
    gyroscopic: bool = True,
    guess=None,
) -> BallState:
    """State of one ball (all balls alike) with the rotor centred, as an array of shape `()`;
    `guess` `(x_r, x_z)` (m) starts the ball solve (e.g. from the preload solve)."""
    wi, wo = race_speeds(speed, rotating)
    ctx = context_from_bearing(bearing, wi, wo, centrifugal, gyroscopic)
    one = jnp.ones(())
    inp = ball_inputs(
        bearing, jnp.zeros(5), one, 0.0 * one, 0.0, 1.0, axial_offset, rotating=rotating
    )
    return solve_balls(inp, ctx, guess=guess)


def continued_guess(
    bearing, speed, axial_offset, guess, rotating, centrifugal, gyroscopic, stages: int = 8
):
    """Centred ball position (m) at `speed` by continuation from `guess` (the position at rest,
    e.g. of the preload solve in `"position"` mode): `stages` ball solves at speeds rising
    linearly to `speed`, each started from the last. Not differentiated (a starting point)."""
    sg = jax.lax.stop_gradient
    bearing, speed, axial_offset = jax.tree_util.tree_map(sg, (bearing, speed, axial_offset))

    def stage(k, g):
        w = speed * (k + 1.0) / stages
        b = centred_balls(bearing, w, axial_offset, rotating, centrifugal, gyroscopic, guess=g)
        ok = b.converged
        return jnp.where(ok, b.x_r, g[0]), jnp.where(ok, b.x_z, g[1])

    return jax.lax.fori_loop(0, stages, stage, tuple(sg(g) for g in guess))


def _pressed_ball(alpha, load, ctx, bearing):
    """The centred ball carrying its share `P / Z` of the axial load through an inner contact
    at angle `alpha` (inner force `P / (Z sin(alpha))` under outer-race control, see
    `PressedInputs`), ball position from its equilibrium against the outer race (F_c, M_G
    included)."""
    c, s = jnp.cos(alpha), jnp.sin(alpha)
    inp = PressedInputs(c, s, load / bearing.n_balls, bearing.outer_ball_offset)
    return solve_balls(inp, ctx)


def _preload_residual(alpha, args):
    """Radial mismatch (units of A) between where the pressed ball puts the inner groove
    centre and where it is, `R_i - R_o` from the outer one: zero at the operating point."""
    load, ctx, bearing = args
    b = _pressed_ball(alpha, load, ctx, bearing)
    reach = bearing.inner_ball_offset + b.inner_deflection
    delta_r = bearing.inner_groove_centre_radius - bearing.outer_groove_centre_radius
    return (b.x_r + reach * jnp.cos(alpha) - delta_r) / bearing.curvature_centre_distance


_PRELOAD_TOLERANCE = 1e-11  # radial mismatch / A at the accepted root (~1e-14 m)
_PRELOAD_STEPS = 60
_ALPHA_BRACKET = (1e-3, 0.5 * math.pi - 1e-3)  # inner contact angle (rad)


def _rigid_angle(bearing, load):
    """Inner contact angle (rad) carrying `load` without F_c, M_G: the contacts as two springs
    in series along the contact line, a few fixed-point sweeps of
    `delta = (P / (Z K sin(alpha)))^(2/3)`, `cos(alpha) = A cos(alpha_0) / (A + delta)`.
    Finite at zero clearance (`alpha_0 = 0`): it starts from 15 degrees."""
    sg = jax.lax.stop_gradient
    big_a = sg(bearing.curvature_centre_distance)
    dr = big_a * jnp.cos(sg(bearing.free_contact_angle))
    k_i, k_o = sg(bearing.inner_hertz_constant), sg(bearing.outer_hertz_constant)
    k = (k_i ** (-2.0 / 3.0) + k_o ** (-2.0 / 3.0)) ** -1.5
    q = sg(load) / bearing.n_balls
    s = jnp.maximum(jnp.sin(sg(bearing.free_contact_angle)), jnp.sin(0.26))
    for _ in range(6):
        dist = big_a + (q / (k * s)) ** (2.0 / 3.0)
        s = jnp.sqrt(jnp.maximum(1.0 - (dr / dist) ** 2, 1e-6))
    lo, hi = _ALPHA_BRACKET
    return jnp.clip(jnp.arcsin(s), lo, hi)


def _preload(bearing, axial_load, speed, rotating, centrifugal, gyroscopic):
    """`(e, result, (x_r, x_z))`: offset, code and the centred ball position (a guess for
    the ball solves at the operating point, which then land on the same equilibrium)."""
    load = jnp.asarray(axial_load, float)
    wi, wo = race_speeds(jnp.asarray(speed, float), rotating)
    ctx = context_from_bearing(bearing, wi, wo, centrifugal, gyroscopic)
    args = (load, ctx, bearing)
    # F_c raises alpha_i above the rigid estimate: half of it is safely below the root, with
    # at most twice the rigid contact forces (a much smaller angle would press the ball with
    # nonsense forces).
    alpha0 = _rigid_angle(bearing, load)
    lo, hi = jnp.maximum(0.5 * alpha0, _ALPHA_BRACKET[0]), _ALPHA_BRACKET[1]
    alpha = scalar_root(_preload_residual, args, alpha0, lo, hi, steps=_PRELOAD_STEPS, xtol=1e-14)
    b = _pressed_ball(alpha, load, ctx, bearing)
    dz = b.x_z + (bearing.inner_ball_offset + b.inner_deflection) * jnp.sin(alpha)
    e = dz - bearing.curvature_centre_distance * jnp.sin(bearing.free_contact_angle)
    sg = jax.lax.stop_gradient
    args_sg = jax.tree_util.tree_map(sg, args)
    resid = _preload_residual(sg(alpha), args_sg)
    ends_ok, ends_carry = [], []
    for a_end in (lo, hi):
        a_end = jnp.asarray(a_end, float)
        end = _pressed_ball(a_end, *args_sg)
        ends_ok.append(jnp.all(end.converged))
        ends_carry.append(_preload_residual(a_end, args_sg))
    g_lo, g_hi = ends_carry
    # (the bracket's expansion may find a "root" beyond 90 deg: not a bearing's contact)
    found = (
        jnp.all(b.converged)
        & (jnp.abs(resid) <= _PRELOAD_TOLERANCE)
        & (alpha > 0)
        & (alpha < 0.5 * math.pi)
    )
    # A root that holds is the answer; otherwise the bracket's ends say why there is none.
    result = first_failure(
        (~(load > 0), RESULTS.preload_not_carried),  # a pull (or NaN) is not a preload
        (found, RESULTS.successful),
        # Inner-race control at speed: the friction 2 M_G / D carries the preload, f_i <= 0.
        (
            (ctx.race_control == "inner") & ~(b.inner_force > 0),
            RESULTS.race_control_not_carried,
        ),
        (~(ends_ok[0] & ends_ok[1]), RESULTS.ball_equilibrium_not_converged),
        # No inner contact angle in (0, 90) deg carries P / Z: at light preload and high speed
        # F_c pushes the ball radially beyond the inner groove centre.
        (~((g_lo > 0) & (g_hi < 0)), RESULTS.preload_not_carried),
        (~jnp.all(b.converged), RESULTS.ball_equilibrium_not_converged),
        (True, RESULTS.preload_not_converged),
    )
    return e, result, (sg(b.x_r), sg(b.x_z))


PRELOAD_MODES = ("force", "position")


def check_preload_mode(preload_mode) -> str:
    """Refuse a `preload_mode` other than `"force"` or `"position"` (by name)."""
    if preload_mode not in PRELOAD_MODES:
        raise ValueError(f"preload_mode must be 'force' or 'position', got {preload_mode!r}")
    return preload_mode


def preload_speed(speed, preload_mode: str):
    """The speed at which the preload offset is solved: the operating `speed` (``"force"``) or
    rest (``"position"``: the offset that carries the load at rest is kept at speed)."""
    check_preload_mode(preload_mode)
    return speed if preload_mode == "force" else 0.0 * speed


def preload(
    bearing, axial_load, speed, rotating, centrifugal, gyroscopic, preload_mode: str = "force"
):
    """The preload rule, in one place: `(e, result, guess)`, the axial offset that carries the
    preload, its code and the centred ball position at `speed` (a guess for the ball solves).

    - `"force"`: the offset is solved at the operating `speed` (a spring preload: the load
      is carried at speed);
    - `"position"`: the offset that carries the load at rest is kept at speed (a rigid
      preload), and the guess is continued from rest to `speed` (`continued_guess`).

    Traceable (jit/vmap/grad; the offset is an implicit function of the inputs). `speed` of the
    rotating ring in rad/s.
    """
    pre_speed = preload_speed(speed, preload_mode)
    e, result, guess = _preload(bearing, axial_load, pre_speed, rotating, centrifugal, gyroscopic)
    if preload_mode == "position":
        guess = continued_guess(bearing, speed, e, guess, rotating, centrifugal, gyroscopic)
    return e, result, guess


def preload_solve(
    bearing: BallBearing,
    axial_load,
    speed,
    rotating: str = "inner",
    centrifugal: bool = True,
    gyroscopic: bool = True,
):
    """Axial compression `e` (m) that makes the centred bearing carry `axial_load` (N), and
    its result code: `(e, result)`, jit/vmap/grad-safe; `speed` of the rotating ring in
    rad/s.

    With the rotor centred every ball carries `P / Z` axially through its inner contact, so
    the unknown is the inner contact angle `alpha_i` on the bracket `(0, pi/2)`: for each
    `alpha_i` the inner force is known, the ball's equilibrium against the outer race (F_c,
    M_G) gives its position, and the residual is the radial mismatch of the inner groove
    centre; `e` follows from the axial one. `bearingjax._implicit.scalar_root` solves
    it (safeguarded Newton; derivatives of every order by the implicit function theorem). This
    formulation is used because the axial load as a function of `e` folds back at light
    preload and speed (two ball equilibria for one `e`), where a root search in `e`
    fails; no division by `sin(alpha_0)` either, so zero clearance works. The axial load on
    the outer ring is the same (`f_o sin(alpha_o) - 2 M_G cos(alpha_o) / D = f_i
    sin(alpha_i)` by the ball's axial balance), so `rotating` only sets the race speeds.

    Codes: `preload_not_carried` (the residual does not change sign on the bracket),
    `ball_equilibrium_not_converged`, `preload_not_converged`.
    """
    e, result, _ = _preload(bearing, axial_load, speed, rotating, centrifugal, gyroscopic)
    return e, result


def preload_offset(
    bearing: BallBearing,
    axial_load,
    speed,
    rotating: str = "inner",
    centrifugal: bool = True,
    gyroscopic: bool = True,
    *,
    throw: bool = True,
):
    """Axial compression `e` (m) that makes the bearing carry `axial_load` (N), rotor centred.

    See `preload_solve` (which also returns the result code). `speed` of the rotating
    ring is in rad/s. `throw=True` raises [`bearingjax.SolverError`][] with the reason
    (under `jit` at run time); `throw=False` returns NaN where the solve failed.
    """
    e, result = preload_solve(bearing, axial_load, speed, rotating, centrifugal, gyroscopic)
    if throw:
        return raise_if_failed(result, "preload_offset", e)
    return jnp.where(is_successful(result), e, jnp.nan)
