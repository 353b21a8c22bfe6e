"""Operating point of a bearing or a spindle: every ball's contact angles, deflections, forces,
centrifugal force, gyroscopic moment, zeta, and the cage and ball spin frequencies, with a
result code saying whether (and why not) the equilibrium was found."""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import BallState
from ._bearing import centred_balls, check_preload_mode, preload
from ._checks import require, require_flag, require_number
from ._config import check_float64
from ._geometry import BallBearing
from ._hertz import contact_ellipse_factor, race_curvatures
from ._results import RESULTS, SolverError, raise_if_failed
from ._rotor import Spindle, SpindleEquilibrium, ball_result, check_spindle, combine_results

__all__ = [
    "OperatingPoint",
    "SolverError",
    "SpindleEquilibrium",
    "check_spindle",
    "convergence_map",
    "operating_point",
    "spindle_operating_point",
]


class OperatingPoint(eqx.Module):
    """One bearing at its operating point. Per-ball arrays have shape `(balls,)` (or
    `(batch..., balls)` under `vmap`); SI units.

    The bearing-level properties (`cage_frequency` etc.) are means over the balls (the last
    axis; all balls are alike under a pure axial load). `result` is a
    [`bearingjax.RESULTS`][] code (one per sample under `vmap`): `successful`, or
    `preload_not_carried`, `preload_not_converged`, `ball_equilibrium_not_converged`,
    `contact_lost` (a ball touches only one race, or none), `nonfinite_value`. The other
    fields of a failed point hold the values where the solve stopped.
    """

    bearing: BallBearing
    balls: BallState
    axial_offset: jnp.ndarray  # preload compression (m)
    speed: jnp.ndarray  # rotor speed (rad/s)
    result: RESULTS
    rotating: str = eqx.field(static=True, default="inner")

    @property
    def success(self):
        """True where `result` is `successful`."""
        return self.result == RESULTS.successful

    @property
    def inner_contact_angle(self):
        """Mean inner contact angle `alpha_i` (rad)."""
        return jnp.mean(self.balls.inner_contact_angle, axis=-1)

    @property
    def outer_contact_angle(self):
        """Mean outer contact angle `alpha_o` (rad)."""
        return jnp.mean(self.balls.outer_contact_angle, axis=-1)

    @property
    def cage_frequency(self):
        """`f_c = omega_c / (2 pi)` (Hz), Eq 16."""
        return jnp.mean(self.balls.cage_speed, axis=-1) / (2 * jnp.pi)

    @property
    def ball_spin_frequency(self):
        """`f_b = |omega_b| / (2 pi)` (Hz), Eq 17 (the sign of omega_b is in `balls`)."""
        return jnp.mean(jnp.abs(self.balls.ball_speed), axis=-1) / (2 * jnp.pi)

    @property
    def shaft_frequency(self):
        """`f = Omega / (2 pi)` (Hz)."""
        return self.speed / (2 * jnp.pi)

    @property
    def inner_race_frequency(self):
        return self.shaft_frequency if self.rotating == "inner" else 0.0 * self.speed

    @property
    def outer_race_frequency(self):
        return self.shaft_frequency if self.rotating == "outer" else 0.0 * self.speed

    @property
    def axial_load(self):
        """Axial load carried by the inner ring (N): `sum f_i sin(alpha_i)`, less the axial
        part of the friction `2 M_G / D` at the inner contact under inner-race control."""
        b = self.balls
        per_ball = b.inner_force * b.sin_inner
        if self.bearing.race_control == "inner":
            d = self.bearing.ball_diameter
            per_ball = per_ball - 2.0 * b.gyroscopic_moment / d * b.cos_inner
        return jnp.sum(per_ball, axis=-1)

    @property
    def traction(self):
        """Largest traction coefficient the race-control hypothesis asks of the controlling
        contact: `|2 M_G / D| / Q` over the balls (`Q` the normal force there). The
        hypothesis holds only where the lubricated contact can carry it (elastohydrodynamic
        traction coefficients are about 0.03-0.1); a value near or above that says the ball
        slips (gyroscopic spinning), which this quasi-static model does not describe."""
        b = self.balls
        q = b.outer_force if self.bearing.race_control == "outer" else b.inner_force
        need = jnp.abs(2.0 * b.gyroscopic_moment / self.bearing.ball_diameter)
        return jnp.max(need / jnp.maximum(q, 1e-300), axis=-1)

    @property
    def jones_ratio(self):
        """Jones's race-control criterion (Harris & Kotzalas, *Advanced Concepts*, ch. 2),
        `Q_o a_o E(e_o) cos(alpha_i - alpha_o) / (Q_i a_i E(e_i))` at each ball's contacts
        (`a` the contact ellipse's semi-major axis, `E` its elliptic integral): above 1 the
        outer contact can hold the ball against spin (outer-race control, the paper's
        hypothesis), below 1 the inner one. The smallest over the balls. A guide, not a
        switch: `race_control` stays the user's choice."""
        bg, b = self.bearing, self.balls
        d, dm = bg.ball_diameter, bg.pitch_diameter

        def axis_and_e(groove, alpha, race):
            rho = race_curvatures(d, groove, dm, alpha, race)
            a_star, e = contact_ellipse_factor(*rho)
            return a_star * (1.0 / sum(rho)) ** (1.0 / 3.0), e

        ai, ao = b.inner_contact_angle, b.outer_contact_angle
        flat = lambda x: jnp.reshape(x, (-1,))  # noqa: E731
        ri, ei = jax.vmap(lambda a: axis_and_e(bg.inner_groove_radius, a, "inner"))(flat(ai))
        ro, eo = jax.vmap(lambda a: axis_and_e(bg.outer_groove_radius, a, "outer"))(flat(ao))
        q_i, q_o = flat(b.inner_force), flat(b.outer_force)
        # a = a* (3 Q / (sum_rho E'))^(1/3): the common factor (3 / E')^(1/3) cancels.
        num = q_o * ro * jnp.cbrt(q_o) * eo * jnp.cos(flat(ai) - flat(ao))
        both = (q_i > 0) & (q_o > 0)  # an unloaded ball has no say (inf where none is loaded)
        ratio = jnp.where(both, num / jnp.where(both, q_i * ri * jnp.cbrt(q_i) * ei, 1.0), jnp.inf)
        return jnp.min(jnp.reshape(ratio, ai.shape), axis=-1)

    @property
    def azimuth(self):
        """Each ball's azimuth `psi_j = 2 pi (j - 1) / Z` (rad, from the x axis towards y):
        ball 1 at the cage angle 0, where `spindle_operating_point` and the static
        equilibrium under loads put the balls."""
        z = self.bearing.n_balls
        return (2.0 * jnp.pi / z) * jnp.arange(z, dtype=float)

    @property
    def unloaded(self):
        """Per ball: True where it touches one race or none (a contact open: `inner_force`
        or `outer_force` 0), e.g. outside the load zone of a radial load larger than the
        preload carries (`Spindle(contact_loss="allow")`)."""
        return ~self.balls.loaded

    @property
    def max_ball_load(self):
        """Largest inner contact force over the balls (N): Stribeck's `Q_max`."""
        return jnp.max(self.balls.inner_force, axis=-1)

    def summary(self) -> dict:
        """Plain-float summary (Hz, degrees, N, micrometres) for printing or JSON."""
        b = self.balls
        return {
            "speed_rpm": float(self.speed * 60 / (2 * np.pi)),
            "cage_frequency_hz": float(self.cage_frequency),
            "ball_spin_frequency_hz": float(self.ball_spin_frequency),
            "inner_contact_angle_deg": float(np.degrees(self.inner_contact_angle)),
            "outer_contact_angle_deg": float(np.degrees(self.outer_contact_angle)),
            "zeta_deg": float(np.degrees(jnp.mean(b.zeta))),
            "inner_force_n": float(jnp.mean(b.inner_force)),
            "outer_force_n": float(jnp.mean(b.outer_force)),
            "inner_deflection_um": float(jnp.mean(b.inner_deflection) * 1e6),
            "outer_deflection_um": float(jnp.mean(b.outer_deflection) * 1e6),
            "centrifugal_force_n": float(jnp.mean(b.centrifugal_force)),
            "gyroscopic_moment_nm": float(jnp.mean(b.gyroscopic_moment)),
            "axial_offset_um": float(self.axial_offset * 1e6),
            "race_control": self.bearing.race_control,
            "traction": float(self.traction),
            "jones_ratio": float(self.jones_ratio),
            "max_ball_load_n": float(self.max_ball_load),
            "min_ball_load_n": float(jnp.min(b.inner_force)),
            "unloaded_balls": int(jnp.sum(self.unloaded)),
        }


def _detail(balls: BallState, result) -> str:
    """Numbers behind a concrete failure, for the error message."""
    if result.is_traced():
        return ""
    try:
        if bool(np.any(np.asarray(result == RESULTS.ball_equilibrium_not_converged))):
            worst = float(np.nanmax(np.abs(np.asarray(balls.residual))))
            return f"(largest force-balance residual {worst:.3g} N)"
        if bool(np.any(np.asarray(result == RESULTS.preload_not_carried))):
            return (
                "(no inner contact angle in (0, 90) deg balances P/Z: the centrifugal force "
                "pushes the balls radially beyond the inner groove centre, or P <= 0)"
            )
        if bool(np.any(np.asarray(result == RESULTS.contact_lost))):
            ni = int(np.sum(np.asarray(balls.inner_deflection) <= 0))
            no = int(np.sum(np.asarray(balls.outer_deflection) <= 0))
            return (
                f"({ni} ball(s) lost contact with the inner race, {no} with the outer race; "
                "unloaded balls)"
            )
    except (TypeError, ValueError):  # pragma: no cover - defensive, message only
        pass
    return ""


def _check_throw(op: OperatingPoint, what: str, throw: bool) -> OperatingPoint:
    require_flag("throw", throw)
    if not throw:
        return op
    return raise_if_failed(op.result, what, op, _detail(op.balls, op.result))


def _validate_op_args(
    bearing, axial_load, speed_rpm, centrifugal, gyroscopic, rotating, preload_mode
):
    check_float64()
    if not isinstance(bearing, BallBearing):
        raise ValueError(f"bearing must be a BallBearing, got {type(bearing).__name__}")
    require_number("axial_load (N)", axial_load)
    require_number("speed_rpm", speed_rpm)
    require("axial_load (N)", axial_load, 0.0)
    require("speed_rpm", speed_rpm, 0.0, low_open=False)
    require_flag("centrifugal", centrifugal)
    require_flag("gyroscopic", gyroscopic)
    if rotating not in ("inner", "outer"):
        raise ValueError(f"rotating must be 'inner' or 'outer', got {rotating!r}")
    check_preload_mode(preload_mode)


def operating_point(
    bearing: BallBearing,
    axial_load: float,
    speed_rpm: float,
    *,
    centrifugal: bool = True,
    gyroscopic: bool = True,
    rotating: str = "inner",
    preload_mode: str = "force",
    throw: bool = True,
) -> OperatingPoint:
    """Operating point of one bearing under a pure axial load at a speed.

    **Arguments:**

    - `bearing`: [`bearingjax.BallBearing`][].
    - `axial_load`: axial load (N), > 0 (the paper's preload, 10 kN).
    - `speed_rpm`: speed of the rotating ring (rev/min), >= 0.
    - `centrifugal`, `gyroscopic`: include F_c (Eq 14) and M_G (Eq 15). Both on by default.
    - `rotating`: `"inner"` or `"outer"`.
    - `preload_mode`: `"force"` (the load is carried at speed) or `"position"` (the axial
      offset that carries the load at rest is kept at speed).
    - `throw`: True raises [`bearingjax.SolverError`][] naming the reason when there is no
      equilibrium (under `jit`: at run time); False returns the point with its `result`
      code. Works under `jit`, `vmap` and `grad` (derivatives by the implicit function
      theorem, every order).

    **Returns:** [`bearingjax.OperatingPoint`][].

    **Raises:** `ValueError` for invalid arguments (checked where concrete).

    Eqs 9-20; the preload is an implicit function solved by a bracketed Newton method.
    """
    _validate_op_args(
        bearing, axial_load, speed_rpm, centrifugal, gyroscopic, rotating, preload_mode
    )
    speed = jnp.asarray(speed_rpm, float) * (2 * np.pi / 60)
    op = _operating_point(
        bearing,
        jnp.asarray(axial_load, float),
        speed,
        centrifugal=centrifugal,
        gyroscopic=gyroscopic,
        rotating=rotating,
        preload_mode=preload_mode,
    )
    return _check_throw(op, "operating_point", throw)


@eqx.filter_jit
def _operating_point(
    bearing, axial_load, speed, *, centrifugal, gyroscopic, rotating, preload_mode
) -> OperatingPoint:
    e, pre_result, guess = preload(
        bearing, axial_load, speed, rotating, centrifugal, gyroscopic, preload_mode
    )
    one = centred_balls(bearing, speed, e, rotating, centrifugal, gyroscopic, guess=guess)
    z = bearing.n_balls
    balls = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (z,) + jnp.shape(x)), one)
    result = combine_results(pre_result, ball_result(balls))
    return OperatingPoint(
        bearing=bearing, balls=balls, axial_offset=e, speed=speed, result=result, rotating=rotating
    )


def spindle_operating_point(spindle: Spindle, q=None, *, throw: bool = True) -> tuple:
    """Operating point of every bearing of a spindle (rotor at displacement `q`, default centred).

    `q="static"`: at the static equilibrium under the spindle's point loads (`spindle.loads`,
    as [`bearingjax.prepare`][] solves it; the centred rotor without loads), with the balls at
    the cage angle 0. Under a radial load the ball loads differ round the bearing
    (`OperatingPoint.max_ball_load`, `.azimuth`), and with `Spindle(contact_loss="allow")`
    the balls outside the load zone are reported in `OperatingPoint.unloaded`.

    **Returns:** tuple of [`bearingjax.OperatingPoint`][], one per bearing, each with its own
    `result` (from `check_spindle`; at `q="static"` the static solve's code first).
    **Raises:** as [`bearingjax.operating_point`][] with `throw=True`, naming the bearing.
    """
    check_float64()
    if not isinstance(spindle, Spindle):
        raise ValueError(f"spindle must be a Spindle, got {type(spindle).__name__}")
    static = None
    if isinstance(q, str):
        if q != "static":
            raise ValueError(f"q must be a displacement of shape (5,), None or 'static', got {q!r}")
        from ._model import prepare  # deferred: the static solve is the time solve's

        static = prepare(spindle, throw=False)
        q = jnp.zeros(5) if static.static_q is None else static.static_q
    q = jnp.zeros(5) if q is None else jnp.asarray(q, float)
    if q.shape != (5,):
        raise ValueError(f"q must have shape (5,) over (x, y, z, theta_x, theta_y), got {q.shape}")
    eq = _check_spindle_jit(spindle, q)
    ops = tuple(
        OperatingPoint(
            bearing=b,
            balls=s,
            axial_offset=e,
            speed=jnp.asarray(spindle.speed, float),
            result=r if static is None else combine_results(static.result, r),
            rotating=spindle.rotating,
        )
        for b, s, e, r in zip(spindle.bearings, eq.balls, eq.offsets, eq.results)
    )
    return tuple(
        _check_throw(op, f"spindle_operating_point, bearing {k}", throw) for k, op in enumerate(ops)
    )


@eqx.filter_jit
def _check_spindle_jit(spindle, q):
    return check_spindle(spindle, q)


def convergence_map(
    bearing: BallBearing,
    axial_loads,
    speeds_rpm,
    *,
    centrifugal: bool = True,
    gyroscopic: bool = True,
    rotating: str = "inner",
    preload_mode: str = "force",
) -> dict:
    """Operating points on a grid of loads x speeds as one compiled program (`vmap`), for
    convergence maps and parameter sweeps.

    **Arguments:** `axial_loads` (N) and `speeds_rpm` (rev/min), 1-D; the rest as
    [`bearingjax.operating_point`][].

    **Returns:** dict of numpy arrays of shape `(loads, speeds)`: `"result"` (code names,
    e.g. `"successful"`, `"contact_lost"`), `"success"` (bool),
    `"inner_contact_angle_deg"`, `"outer_contact_angle_deg"`, `"cage_frequency_hz"`,
    `"shaft_frequency_hz"`, `"axial_load_n"` (carried), `"residual_n"` (largest ball
    force-balance residual), `"axial_offset_m"`, `"inner_deflection_m"`,
    `"outer_deflection_m"`, `"pitch_diameter_m"`, plus `"axial_loads"` and
    `"speeds_rpm"`. Values of failed points are where the solve stopped.
    """
    from ._results import code_names

    _validate_op_args(bearing, 1.0, 0.0, centrifugal, gyroscopic, rotating, preload_mode)
    loads = jnp.asarray(axial_loads, float)
    speeds = jnp.asarray(speeds_rpm, float) * (2 * np.pi / 60)
    out = _map(
        bearing,
        loads,
        speeds,
        centrifugal=centrifugal,
        gyroscopic=gyroscopic,
        rotating=rotating,
        preload_mode=preload_mode,
    )
    res = out.pop("result")
    out = {k: np.asarray(v) for k, v in out.items()}
    out["result"] = code_names(res)
    out["success"] = out["result"] == "successful"
    out["axial_loads"] = np.asarray(loads)
    out["speeds_rpm"] = np.asarray(speeds_rpm, float)
    return out


@eqx.filter_jit
def _map(bearing, loads, speeds, **kw):
    def one(p, w):
        op = _operating_point(bearing, p, w, **kw)
        b = op.balls
        return {
            "result": op.result,
            "inner_contact_angle_deg": jnp.degrees(op.inner_contact_angle),
            "outer_contact_angle_deg": jnp.degrees(op.outer_contact_angle),
            "cage_frequency_hz": op.cage_frequency,
            "shaft_frequency_hz": op.shaft_frequency,
            "axial_load_n": op.axial_load,
            "residual_n": jnp.max(jnp.abs(b.residual)),
            "axial_offset_m": op.axial_offset,
            "inner_deflection_m": b.inner_deflection[0],
            "outer_deflection_m": b.outer_deflection[0],
            "pitch_diameter_m": b.pitch_diameter[0],
        }

    return jax.vmap(lambda p: jax.vmap(lambda w: one(p, w))(speeds))(loads)
