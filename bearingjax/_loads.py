"""External loads on the rotor: constant point loads (a radial or axial force and a moment at
an axial station: gravity, a belt, a cutting load) and rotating unbalance (mass x eccentricity
at a station, at 1x), in the rotor's generalised coordinates `(x, y, z, theta_x, theta_y)`.

A force `F = (F_x, F_y, F_z)` at axial station `z_s` (m from the mass centre, the coordinate
of `Spindle.positions`) acts on the rotor with the moment `r x F`, `r = (0, 0, z_s)`:
`M_x = -z_s F_y`, `M_y = z_s F_x`, the convention of the bearing loads (`rotor_load`).

Unbalance: a mass `m` at radius `e` (`mass_eccentricity = m e`, kg m) turning with the rotor
(`+z`, x towards y) pulls with `m e Omega^2 (cos(Omega t + phase), sin(Omega t + phase))`; at
`t = 0` and `phase = 0` it points along `+x` (a convention of bearingjax, the paper has no
external load; pinned by tests/test_loads.py).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._checks import concrete_array, real
from ._custom_types import Array

__all__ = [
    "PointLoad",
    "Unbalance",
    "gravity",
    "constant_load",
    "external_load",
    "has_external_load",
]

STANDARD_GRAVITY = 9.80665  # m/s^2


def _vector(name, value, n):
    a = jnp.asarray(value, dtype=float)
    if a.shape != (n,):
        raise ValueError(f"{name} must have {n} components, got shape {a.shape}")
    c = concrete_array(a)
    if c is not None and not np.all(np.isfinite(c)):
        raise ValueError(f"{name} must be finite, got {c}")
    return a


class PointLoad(eqx.Module):
    """A constant load on the rotor at an axial station.

    **Fields:** `force` `(F_x, F_y, F_z)` (N); `station` (m from the rotor's mass centre, as
    `Spindle.positions`); `moment` `(M_x, M_y)` (N m) added to that of the force. E.g.
    `PointLoad((0.0, -500.0, 0.0))`: 500 N downwards at the mass centre.

    An axial component adds to the preload of the bearings it pushes against and relieves the
    others; a radial one makes the ball loads unequal (the load zone) and the bearing's
    stiffness vary with the cage angle (the varying-compliance lines at `Z f_c`).
    """

    force: Array
    station: Array
    moment: Array

    def __init__(self, force, station=0.0, moment=(0.0, 0.0)):
        self.force = _vector("PointLoad.force (N)", force, 3)
        self.station = jnp.asarray(real("PointLoad.station (m)", station), dtype=float)
        self.moment = _vector("PointLoad.moment (N m)", moment, 2)

    def generalised(self) -> Array:
        """`(F_x, F_y, F_z, M_x, M_y)` on the rotor's coordinates."""
        f, z = self.force, self.station
        return jnp.stack([f[0], f[1], f[2], self.moment[0] - z * f[1], self.moment[1] + z * f[0]])


class Unbalance(eqx.Module):
    """Rotating unbalance: `mass_eccentricity = m e` (kg m, >= 0) at axial `station` (m), at
    angle `phase` (rad) on the rotor at `t = 0`. Its force `m e Omega^2` turns with the rotor
    (1x). ISO 21940-11 grades give `e Omega` (mm/s): G2.5 at 10000 rpm is `e` = 2.4 um."""

    mass_eccentricity: Array
    station: Array
    phase: Array

    def __init__(self, mass_eccentricity, station=0.0, phase=0.0):
        self.mass_eccentricity = jnp.asarray(
            real("Unbalance.mass_eccentricity (kg m)", mass_eccentricity, low=0.0, low_open=False),
            dtype=float,
        )
        self.station = jnp.asarray(real("Unbalance.station (m)", station), dtype=float)
        self.phase = jnp.asarray(real("Unbalance.phase (rad)", phase), dtype=float)

    def generalised(self, speed, t) -> Array:
        """`(F_x, F_y, 0, M_x, M_y)` at time `t` (s) and rotor speed `speed` (rad/s)."""
        a = self.mass_eccentricity * speed**2
        ang = speed * t + self.phase
        fx, fy = a * jnp.cos(ang), a * jnp.sin(ang)
        z = self.station
        return jnp.stack([fx, fy, jnp.zeros_like(fx), -z * fy, z * fx])


def gravity(rotor, direction=(0.0, -1.0, 0.0), g: float = STANDARD_GRAVITY) -> PointLoad:
    """The rotor's weight as a [`bearingjax.PointLoad`][] at its mass centre: `rotor.mass g`
    along `direction` (a unit vector is made of it; default `-y`, a horizontal shaft)."""
    d = np.asarray(direction, dtype=float)
    if d.shape != (3,) or not np.all(np.isfinite(d)) or np.linalg.norm(d) == 0:
        raise ValueError(f"direction must be a non-zero 3-vector, got {direction!r}")
    g = real("g (m/s^2)", g, low=0.0, low_open=False)
    return PointLoad(rotor.mass * g * jnp.asarray(d / np.linalg.norm(d)))


def check_loads(loads) -> tuple:
    """`Spindle.loads` as a tuple of PointLoad / Unbalance (ValueError otherwise)."""
    if isinstance(loads, (PointLoad, Unbalance)):
        loads = (loads,)
    loads = tuple(loads)
    for k, ld in enumerate(loads):
        if not isinstance(ld, (PointLoad, Unbalance)):
            raise ValueError(
                f"loads[{k}] must be a bearingjax.PointLoad or bearingjax.Unbalance, got "
                f"{type(ld).__name__}"
            )
    return loads


def has_external_load(spindle) -> bool:
    """Static: whether anything but the bearings acts on the rotor (loads, or the thrust that
    holds unopposed bearings); a spindle without keeps its programs."""
    return bool(spindle.loads) or sum(spindle.contact_signs) != 0


def constant_load(spindle) -> Array:
    """The constant external load on the rotor, `(5,)` generalised: the point loads and the
    spindle's `thrust` (zeros when there are none)."""
    out = jnp.zeros(5)
    for ld in spindle.loads:
        if isinstance(ld, PointLoad):
            out = out + ld.generalised()
    if sum(spindle.contact_signs) != 0:
        out = out.at[2].add(spindle.thrust)
    return out


def external_load(spindle, t) -> Array:
    """All external loads on the rotor at time `t`, `(5,)` generalised."""
    out = constant_load(spindle)
    for ld in spindle.loads:
        if isinstance(ld, Unbalance):
            out = out + ld.generalised(spindle.speed, t)
    return out


def has_point_loads(loads) -> bool:
    return any(isinstance(ld, PointLoad) for ld in loads)
