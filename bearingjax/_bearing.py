"""One bearing on the rotor: groove-centre distances (Eq 10), ball equilibrium, and the forces
and moments on the rotor (Eqs 21-22); the preload offset as an implicit function.

Frames. The rotor frame has its origin at the rotor's mass centre, ``z`` along the shaft.
Each bearing sits at axial position ``z_k`` with a contact-angle sign ``s_k = +-1``: in the
bearing's *local* frame the axial coordinate is ``s_k z``, so that every bearing has positive
contact angles locally. ``s_k`` encodes the arrangement (see :class:`~bearingjax.Spindle`).

Rotor displacement ``q = (x, y, z, theta_x, theta_y)`` (m, rad). Small rotations, as Eq 10.
"""

import equinox as eqx
import jax
import jax.numpy as jnp

from ._ball import BallInputs, BallState, context_from_bearing, solve_balls
from ._custom_types import Array
from ._geometry import BallBearing


class ContactPerturbation(eqx.Module):
    """Waviness and oversize seen by each ball at one instant (m), arrays ``(balls,)``.

    Signs follow Eq 10: each race's waviness ``(p, q)`` displaces that race's groove-curvature
    centre along the bearing's local ``+r`` (outward) and ``+z`` axes, so the groove-centre
    distance changes by ``p_i - p_o`` radially and ``q_i - q_o`` axially. Positive inner
    waviness therefore compresses the balls more; positive outer waviness (the outer groove
    centre moving outward, or along ``+z`` towards the inner one) compresses them less.
    ``ball_inner``/``ball_outer`` are the ball waviness ``w_ij``, ``w_oj`` at the two contacts
    and ``oversize`` the ``h_j`` of Eq 9.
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
    return g_r @ q, g_z @ q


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
    - `q`: rotor displacement ``(x, y, z, theta_x, theta_y)``, shape ``(5,)`` (m, rad).
    - `cos_psi`, `sin_psi`: ball azimuths, shape ``(balls,)``.
    - `position`: the bearing's axial position ``z_k`` (m) from the mass centre.
    - `sign`: contact-angle sign ``s_k`` (+1 or -1).
    - `axial_offset`: preload compression ``e_k`` (m) added to ``A sin(alpha_0)``.
    - `perturbation`: :class:`ContactPerturbation` (race waviness Eqs 1-4, ball waviness
      Eqs 5-6, oversize).
    - `rotating`: ``"inner"`` (the rotor carries the inner rings, the paper's case) or
      ``"outer"`` (the rotor carries the outer rings).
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
    """Force and moment of one bearing *on the rotor*, ``(F_x, F_y, F_z, M_x, M_y)`` (N, N m).

    Eq 21 gives the load that the rotor exerts on the balls (its equations of motion read
    ``m x'' + F_x = 0``); this function returns the opposite, the load on the rotor, so that
    ``m x'' = F_x``. The normal contact force acts through the groove-curvature centre; the
    race-control friction ``lambda M_G / D`` acts at the contact point (the ``e_ij`` terms of
    Eq 22). With inner-race rotation and outer-race control (``lambda_i = 0``) the friction
    term vanishes, as in the paper.
    """
    big_a = bearing.curvature_centre_distance
    dz0 = big_a * jnp.sin(bearing.free_contact_angle) + axial_offset
    d = bearing.ball_diameter
    ci, si = balls.cos_inner, balls.sin_inner
    co, so = balls.cos_outer, balls.sin_outer
    if rotating == "inner":
        # Force of the balls on the inner ring, local (r, z): -f_i (cos, sin); lambda_i = 0.
        fr, fz = -balls.inner_force * ci, -balls.inner_force * si
        rad = bearing.inner_groove_centre_radius
        ax = position + sign * 0.5 * dz0
        fr_f = fz_f = jnp.zeros_like(fr)
        rad_c, ax_c = rad, ax
    else:
        # Force of the balls on the outer ring: f_o (cos, sin) + (2 M_G / D)(sin, -cos).
        fr, fz = balls.outer_force * co, balls.outer_force * so
        friction = 2.0 * balls.gyroscopic_moment / d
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
        return jnp.stack([fx.sum(), fy.sum(), fzg.sum(), mx.sum(), my.sum()])

    return load(fr, fz, rad, ax) + load(fr_f, fz_f, rad_c, ax_c)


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
) -> BallState:
    """State of one ball (all balls alike) with the rotor centred, as an array of shape ``()``."""
    wi, wo = race_speeds(speed, rotating)
    ctx = context_from_bearing(bearing, wi, wo, centrifugal, gyroscopic)
    return _centred_balls(bearing, ctx, axial_offset, rotating)


def _centred_balls(bearing, ctx, axial_offset, rotating):
    one = jnp.ones(())
    inp = ball_inputs(
        bearing, jnp.zeros(5), one, 0.0 * one, 0.0, 1.0, axial_offset, rotating=rotating
    )
    return solve_balls(inp, ctx)


PRELOAD_NEWTON_STEPS = 30


def preload_offset(
    bearing: BallBearing,
    axial_load,
    speed,
    rotating: str = "inner",
    centrifugal: bool = True,
    gyroscopic: bool = True,
):
    """Axial compression ``e`` (m) that makes the bearing carry `axial_load` (N), rotor centred.

    A scalar Newton solve of ``Z Q_z(e) = P`` over the nested ball equilibrium, differentiated
    by the implicit function theorem: the iterations run under ``stop_gradient`` and one last
    Newton step with live inputs carries the exact derivative ``de/dtheta = -g_theta / g_e``
    (the same rule as ``optimistix.ImplicitAdjoint``, with a much smaller program to compile,
    which matters for second derivatives such as d stiffness / d geometry). Newton starts from
    the no-centrifugal estimate, above the root, where the load is convex in ``e``, so it
    converges monotonically. Returns NaN if it did not converge (top-level callers raise).

    **Arguments:** `bearing`, `axial_load` (N), `speed` of the rotating ring (rad/s),
    `rotating`, `centrifugal`, `gyroscopic` as in :func:`~bearingjax.operating_point`.
    """
    big_a = bearing.curvature_centre_distance
    a0 = bearing.free_contact_angle
    z = bearing.n_balls
    k = jax.lax.stop_gradient(bearing.inner_hertz_constant)
    # Rigid-geometry estimate without centrifugal effects: two equal springs in series.
    q_ball = axial_load / (z * jnp.sin(a0))
    e0 = jax.lax.stop_gradient(2.0 * (q_ball / k) ** (2.0 / 3.0) / jnp.sin(a0))
    e0 = jnp.maximum(e0, jax.lax.stop_gradient(1e-4 * big_a))
    wi, wo = race_speeds(jnp.asarray(speed, float), rotating)
    ctx = context_from_bearing(bearing, wi, wo, centrifugal, gyroscopic)
    load = jnp.asarray(axial_load, float)

    def g(u, load, ctx, bearing):
        b = _centred_balls(bearing, ctx, u * e0, rotating)
        if rotating == "inner":
            total = z * b.inner_force * b.sin_inner
        else:
            # The outer ring (on the rotor) is pushed along +z_local by the balls.
            total = z * rotor_load(
                bearing, _expand(b), jnp.ones(1), jnp.zeros(1), 0.0, 1.0, u * e0, rotating
            )[2]
        return total / load - 1.0

    dg = jax.grad(g)
    sg = jax.lax.stop_gradient
    args_sg = (sg(load), jax.tree_util.tree_map(sg, ctx), jax.tree_util.tree_map(sg, bearing))
    u = jax.lax.fori_loop(
        0, PRELOAD_NEWTON_STEPS, lambda _, u: u - g(u, *args_sg) / dg(u, *args_sg), jnp.ones(())
    )
    u = sg(u)
    resid = g(u, *args_sg)
    u = u - g(u, load, ctx, bearing) / sg(dg(u, *args_sg))
    ok = jnp.isfinite(u) & (jnp.abs(resid) < 1e-10)
    return jnp.where(ok, u * e0, jnp.nan)


def _expand(b: BallState) -> BallState:
    return jax.tree_util.tree_map(lambda x: jnp.reshape(x, (1,) + jnp.shape(x)), b)
