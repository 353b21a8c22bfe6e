"""Operating point of a bearing or a spindle: every ball's contact angles, deflections, forces,
centrifugal force, gyroscopic moment, zeta, and the cage and ball spin frequencies."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._ball import BallState
from ._bearing import centred_balls, preload_offset
from ._config import check_float64
from ._geometry import BallBearing, _require
from ._results import SolverError
from ._rotor import Spindle, bearing_loads




class OperatingPoint(eqx.Module):
    """One bearing at its operating point. Per-ball arrays have shape ``(balls,)`` (or
    ``(batch..., balls)`` under ``vmap``); SI units.

    The bearing-level properties (``cage_frequency`` etc.) are means over the balls (the last
    axis; all balls are alike under a pure axial load).
    """

    bearing: BallBearing
    balls: BallState
    axial_offset: jnp.ndarray  # preload compression (m)
    speed: jnp.ndarray  # rotor speed (rad/s)
    rotating: str = eqx.field(static=True, default="inner")

    @property
    def inner_contact_angle(self):
        """Mean inner contact angle ``alpha_i`` (rad)."""
        return jnp.mean(self.balls.inner_contact_angle, axis=-1)

    @property
    def outer_contact_angle(self):
        """Mean outer contact angle ``alpha_o`` (rad)."""
        return jnp.mean(self.balls.outer_contact_angle, axis=-1)

    @property
    def cage_frequency(self):
        """``f_c = omega_c / (2 pi)`` (Hz), Eq 16."""
        return jnp.mean(self.balls.cage_speed, axis=-1) / (2 * jnp.pi)

    @property
    def ball_spin_frequency(self):
        """``f_b = |omega_b| / (2 pi)`` (Hz), Eq 17 (the sign of omega_b is in ``balls``)."""
        return jnp.mean(jnp.abs(self.balls.ball_speed), axis=-1) / (2 * jnp.pi)

    @property
    def shaft_frequency(self):
        """``f = Omega / (2 pi)`` (Hz)."""
        return self.speed / (2 * jnp.pi)

    @property
    def inner_race_frequency(self):
        return self.shaft_frequency if self.rotating == "inner" else 0.0 * self.speed

    @property
    def outer_race_frequency(self):
        return self.shaft_frequency if self.rotating == "outer" else 0.0 * self.speed

    @property
    def axial_load(self):
        """Axial load carried by the inner ring (N)."""
        b = self.balls
        return jnp.sum(b.inner_force * b.sin_inner, axis=-1)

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
        }


def _check(op: OperatingPoint, what: str) -> OperatingPoint:
    b = op.balls
    if not np.all(np.isfinite(np.asarray(op.axial_offset))):
        raise SolverError(
            f"{what}: the preload solve failed; the axial load cannot be carried by this "
            "bearing at this speed (check axial_load > 0 and the geometry)"
        )
    if not bool(np.all(np.asarray(b.converged))):
        worst = float(np.max(np.abs(np.asarray(b.residual))))
        raise SolverError(f"{what}: ball equilibrium did not converge (residual {worst:.3g} N)")
    if not bool(np.all(np.asarray(b.inner_deflection) > 0)):
        n = int(np.sum(np.asarray(b.inner_deflection) <= 0))
        raise ValueError(
            f"{what}: {n} ball(s) lost contact with the inner race (unloaded balls); "
            "increase the preload or reduce the speed"
        )
    return op


def operating_point(
    bearing: BallBearing,
    axial_load: float,
    speed_rpm: float,
    *,
    centrifugal: bool = True,
    gyroscopic: bool = True,
    rotating: str = "inner",
    preload_mode: str = "force",
) -> OperatingPoint:
    """Operating point of one bearing under a pure axial load at a speed.

    **Arguments:**
    - `bearing`: :class:`~bearingjax.BallBearing`.
    - `axial_load`: axial load (N), > 0 (the paper's preload, 10 kN).
    - `speed_rpm`: speed of the rotating ring (rev/min), >= 0.
    - `centrifugal`, `gyroscopic`: include F_c (Eq 14) and M_G (Eq 15). Both on by default.
    - `rotating`: ``"inner"`` or ``"outer"``.
    - `preload_mode`: ``"force"`` (the load is carried at speed) or ``"position"`` (the axial
      offset that carries the load at rest is kept at speed).

    **Returns:** :class:`OperatingPoint`.

    **Raises:** ``ValueError`` for an invalid load or speed or unloaded balls,
    :class:`SolverError` if the equilibrium or preload solve does not converge.

    Eqs 9-20; the preload is an implicit function solved by ``optimistix.root_find``.
    """
    check_float64()
    _require("axial_load (N)", axial_load, 0.0)
    _require("speed_rpm", speed_rpm, 0.0, low_open=False)
    if preload_mode not in ("force", "position"):
        raise ValueError(f"preload_mode must be 'force' or 'position', got {preload_mode!r}")
    op = operating_point_traced(
        bearing, jnp.asarray(axial_load, float), jnp.asarray(speed_rpm * 2 * np.pi / 60, float), centrifugal=centrifugal,
        gyroscopic=gyroscopic, rotating=rotating, preload_mode=preload_mode,
    )
    return _check(op, "operating_point")


@eqx.filter_jit
def operating_point_traced(
    bearing, axial_load, speed, *, centrifugal=True, gyroscopic=True, rotating="inner",
    preload_mode="force",
) -> OperatingPoint:
    """As :func:`operating_point` but with `speed` in rad/s and no checks: safe under
    ``jit``/``vmap``/``grad`` (failures show as NaN offset and ``balls.converged``)."""
    speed = jnp.asarray(speed, float)
    pre_speed = speed if preload_mode == "force" else 0.0 * speed
    e = preload_offset(bearing, axial_load, pre_speed, rotating, centrifugal, gyroscopic)
    one = centred_balls(bearing, speed, e, rotating, centrifugal, gyroscopic)
    z = bearing.n_balls
    balls = jax_tree_broadcast(one, (z,))
    return OperatingPoint(bearing=bearing, balls=balls, axial_offset=e, speed=speed, rotating=rotating)


def jax_tree_broadcast(tree, shape):
    import jax

    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, shape + jnp.shape(x)), tree)


def spindle_operating_point(spindle: Spindle, q=None) -> tuple:
    """Operating point of every bearing of a spindle (rotor at displacement `q`, default centred).

    **Returns:** tuple of :class:`OperatingPoint`, one per bearing. **Raises:** as
    :func:`operating_point`.
    """
    check_float64()
    q = jnp.zeros(5) if q is None else jnp.asarray(q, float)
    offsets, states = _spindle_state(spindle, q)
    ops = tuple(
        OperatingPoint(bearing=b, balls=s, axial_offset=e, speed=jnp.asarray(spindle.speed, float),
                       rotating=spindle.rotating)
        for b, s, e in zip(spindle.bearings, states, offsets)
    )
    for k, op in enumerate(ops):
        _check(op, f"bearing {k}")
    return ops


@eqx.filter_jit
def _spindle_state(spindle, q):
    offsets = spindle.axial_offsets()
    _, states = bearing_loads(spindle, q, offsets)
    return offsets, states
