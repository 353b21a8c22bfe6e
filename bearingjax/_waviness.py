"""Waviness of races and balls and ball oversize (paper Eqs 1-6, 9).

Race waviness of order `l` is a sinusoid fixed to the race: the ball `j` at azimuth
`psi_j = omega_c t + 2 pi (j-1)/Z` sees the race point at race angle `psi_j - omega_r t`,

    p_j(t) = sum_l A_l cos(l (psi_j - omega_r t) + alpha_l)
           = sum_l A_l cos(-l (omega_r - omega_c) t + 2 pi l (j-1)/Z + alpha_l)      (Eqs 1-4)

Ball waviness spins with the ball; the outer contact is half a ball turn ahead (Eqs 5-6):
`w_ij = sum_l C_jl cos(l omega_b t + gamma_jl)`,
`w_oj = sum_l C_jl cos(l omega_b (t + pi/omega_b) + gamma_jl)`. Amplitudes and phases are
differentiable leaves; orders are static.

Sign conventions (the bearing's local frame), as Eq 10 states them: race waviness `(p, q)`
displaces the race's groove-curvature centre along local `+r` and `+z`, and enters the
groove-centre distance as `p_i - p_o` and `q_i - q_o`. Positive inner waviness stands proud
toward the balls (more compression); positive outer waviness recedes from them (less).
"""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._bearing import ContactPerturbation
from ._checks import as_float_array, concrete_array
from ._custom_types import Array

# The component vocabulary, defined once: every module that names waviness components (study
# files, distributions, the misfit, the Monte Carlo) imports these. A new component is a field of
# Waviness plus an entry here (and its physics in `Waviness.perturbation`).
RACE_COMPONENTS = ("inner_radial", "outer_radial", "inner_axial", "outer_axial")
"""Race waviness components (fields of [`bearingjax.Waviness`][] holding a
[`bearingjax.RaceWaviness`][])."""
COMPONENTS = RACE_COMPONENTS + ("balls",)
"""Waviness components: the race components and the balls' (a [`bearingjax.BallWaviness`][])."""
LINE_FAMILY = {
    "inner_radial": "inner",
    "inner_axial": "inner",
    "outer_radial": "outer",
    "outer_axial": "outer",
    "balls": "ball",
}
"""Frequency family of Tables 3-5 (`"inner"`, `"outer"`, `"ball"`) of each component."""
RACE_DIRECTION = {
    "inner_radial": "radial",
    "outer_radial": "radial",
    "inner_axial": "axial",
    "outer_axial": "axial",
}
"""Direction in which each race component displaces its groove centre (Eq 10). The race
components are also the first four [`bearingjax.internal.ContactPerturbation`][] inputs, in
the order of `RACE_COMPONENTS`."""


def _check_orders(orders, what):
    if not isinstance(orders, tuple):
        raise TypeError(f"{what} orders must be a tuple of integers, got {orders!r}")
    for o in orders:
        if isinstance(o, (bool, np.bool_)) or not isinstance(o, (int, np.integer)) or o < 1:
            raise ValueError(f"{what} orders must be integers >= 1, got {orders!r}")
    if len(set(orders)) != len(orders):
        raise ValueError(f"{what} orders must be distinct, got {orders!r}")


def _order(order, what):
    """An integer waviness order from an int or an integral float; 16.5 is refused."""
    if isinstance(order, (bool, np.bool_)) or not isinstance(
        order, (int, float, np.integer, np.floating)
    ):
        raise ValueError(f"{what} order must be an integer >= 1, got {order!r}")
    if float(order) != int(order) or order < 1:
        raise ValueError(f"{what} order must be an integer >= 1, got {order!r}")
    return int(order)


def _check_values(amplitudes, phases, what):
    """Concrete amplitudes must be finite and >= 0 (a sign is a phase of pi), phases finite."""
    a, p = concrete_array(amplitudes), concrete_array(phases)
    if a is not None:
        if not np.all(np.isfinite(a)):
            raise ValueError(f"{what} amplitudes contain NaN or inf: {a}")
        if np.any(a < 0):
            raise ValueError(
                f"{what} amplitudes must be >= 0 (m), got {a}; a negative amplitude is a phase "
                "shift of pi"
            )
    if p is not None and not np.all(np.isfinite(p)):
        raise ValueError(f"{what} phases contain NaN or inf: {p}")


class RaceWaviness(eqx.Module):
    """Sinusoidal waviness of one race surface: `orders` (static ints), `amplitudes` (m) and
    `phases` (rad), arrays of shape `(len(orders),)`."""

    orders: tuple = eqx.field(static=True)
    amplitudes: Array = eqx.field(converter=as_float_array)
    phases: Array = eqx.field(converter=as_float_array)

    def __check_init__(self):
        _check_orders(self.orders, "waviness")
        n = len(self.orders)
        if self.amplitudes.shape != (n,) or self.phases.shape != (n,):
            raise ValueError(
                f"amplitudes {self.amplitudes.shape} and phases {self.phases.shape} must have "
                f"shape ({n},), one per order {self.orders}"
            )
        _check_values(self.amplitudes, self.phases, "race waviness")

    @classmethod
    def none(cls) -> "RaceWaviness":
        return cls((), jnp.zeros(0), jnp.zeros(0))

    @classmethod
    def single(cls, order: int, amplitude: float, phase: float = 0.0) -> "RaceWaviness":
        """One order with amplitude (m) and phase (rad)."""
        order = _order(order, "race waviness")
        return cls(
            (order,),
            jnp.reshape(jnp.asarray(amplitude, float), (1,)),
            jnp.reshape(jnp.asarray(phase, float), (1,)),
        )

    def at(self, ball_angle_on_race: Array) -> Array:
        """Waviness (m) under balls whose position on the race is `ball_angle_on_race` (rad)."""
        if not self.orders:
            return jnp.zeros_like(ball_angle_on_race)
        l = jnp.asarray(self.orders, float)
        arg = l * ball_angle_on_race[..., None] + self.phases
        return jnp.sum(self.amplitudes * jnp.cos(arg), axis=-1)


class BallWaviness(eqx.Module):
    """Waviness of every ball: `orders` (static), `amplitudes` and `phases` of shape
    `(balls, len(orders))` (m, rad)."""

    orders: tuple = eqx.field(static=True)
    amplitudes: Array = eqx.field(converter=as_float_array)
    phases: Array = eqx.field(converter=as_float_array)

    def __check_init__(self):
        _check_orders(self.orders, "ball waviness")
        if self.amplitudes.shape != self.phases.shape or self.amplitudes.shape[-1:] != (
            len(self.orders),
        ):
            raise ValueError(
                f"ball waviness amplitudes {self.amplitudes.shape} and phases {self.phases.shape} "
                f"must both have shape (balls, {len(self.orders)})"
            )
        _check_values(self.amplitudes, self.phases, "ball waviness")

    @classmethod
    def none(cls, n_balls: int) -> "BallWaviness":
        return cls((), jnp.zeros((n_balls, 0)), jnp.zeros((n_balls, 0)))

    @classmethod
    def uniform(
        cls, n_balls: int, order: int, amplitude: float, phases="random", seed: int = 0, balls=None
    ) -> "BallWaviness":
        """All balls (or the listed `balls`) with one waviness order of one amplitude (m).

        `phases`: `"random"` (uniform in [0, 2 pi), reproducible with `seed`; the default
        used for the paper's cases), `"identical"` (all zero), or an array `(balls,)`.
        """
        if isinstance(phases, str):
            if phases == "random":
                ph = np.random.default_rng(seed).uniform(0, 2 * np.pi, n_balls)
            elif phases == "identical":
                ph = np.zeros(n_balls)
            else:
                raise ValueError(
                    f"phases must be 'random', 'identical' or an array, got {phases!r}"
                )
        else:
            ph = np.asarray(phases, float)
        amp = np.full(n_balls, float(amplitude))
        if balls is not None:
            mask = np.zeros(n_balls, bool)
            mask[list(balls)] = True
            amp = np.where(mask, amp, 0.0)
        return cls(
            (_order(order, "ball waviness"),), jnp.asarray(amp[:, None]), jnp.asarray(ph[:, None])
        )

    def at(self, spin_angle: Array) -> tuple[Array, Array]:
        """`(w_i, w_o)` (m) of every ball for a ball spin angle `omega_b t` (Eqs 5-6)."""
        n = self.amplitudes.shape[0]
        if not self.orders:
            z = jnp.zeros((n,)) * spin_angle
            return z, z
        l = jnp.asarray(self.orders, float)
        arg = l * spin_angle + self.phases
        w_i = jnp.sum(self.amplitudes * jnp.cos(arg), axis=-1)
        w_o = jnp.sum(self.amplitudes * jnp.cos(arg + l * jnp.pi), axis=-1)
        return w_i, w_o


class Waviness(eqx.Module):
    """All imperfections of one bearing (Eqs 1-6, 9): radial (`p`) and axial (`q`) waviness of
    the inner and outer race, waviness of each ball and the oversize `h_j` of each ball (m).

    Build with keywords, e.g. `Waviness.none(16)` or
    `Waviness(n_balls=16, inner_radial=RaceWaviness.single(16, 1e-6))`.
    """

    inner_radial: RaceWaviness
    outer_radial: RaceWaviness
    inner_axial: RaceWaviness
    outer_axial: RaceWaviness
    balls: BallWaviness
    oversize: Array

    def __init__(
        self,
        n_balls: int,
        inner_radial=None,
        outer_radial=None,
        inner_axial=None,
        outer_axial=None,
        balls=None,
        oversize=None,
    ):
        self.inner_radial = inner_radial or RaceWaviness.none()
        self.outer_radial = outer_radial or RaceWaviness.none()
        self.inner_axial = inner_axial or RaceWaviness.none()
        self.outer_axial = outer_axial or RaceWaviness.none()
        self.balls = balls or BallWaviness.none(n_balls)
        self.oversize = jnp.zeros(n_balls) if oversize is None else jnp.asarray(oversize, float)
        if isinstance(n_balls, bool) or not isinstance(n_balls, (int, np.integer)) or n_balls < 3:
            raise ValueError(f"n_balls = {n_balls!r} must be an integer >= 3")
        for name in RACE_COMPONENTS:
            if not isinstance(getattr(self, name), RaceWaviness):
                raise TypeError(
                    f"{name} must be a RaceWaviness, got {type(getattr(self, name)).__name__}"
                )
        if not isinstance(self.balls, BallWaviness):
            raise TypeError(f"balls must be a BallWaviness, got {type(self.balls).__name__}")
        if self.balls.amplitudes.shape[0] != n_balls or self.oversize.shape != (n_balls,):
            raise ValueError(
                f"ball waviness ({self.balls.amplitudes.shape[0]} rows) and oversize (shape "
                f"{self.oversize.shape}) must have one row per ball (n_balls = {n_balls})"
            )
        ov = concrete_array(self.oversize)
        if ov is not None and not np.all(np.isfinite(ov)):
            raise ValueError(f"oversize contains NaN or inf: {ov}")

    @classmethod
    def none(cls, n_balls: int) -> "Waviness":
        return cls(n_balls)

    @property
    def n_balls(self) -> int:
        return self.oversize.shape[0]

    def amplitude_arrays(self) -> dict:
        """`{component: amplitudes (m)}` of every component, for checks and summaries."""
        out = {name: getattr(self, name).amplitudes for name in COMPONENTS}
        out["oversize"] = jnp.abs(self.oversize)
        return out

    def components(self) -> list:
        """`(component, order)` pairs present, for labelling spectra."""
        out = []
        for name in COMPONENTS:
            fam = LINE_FAMILY[name]
            out += [(fam, o) for o in getattr(self, name).orders if (fam, o) not in out]
        if not isinstance(self.oversize, jnp.ndarray) or bool(
            np.any(np.asarray(self.oversize) != 0)
        ):
            out.append(("oversize", 1))
        return out

    def perturbation(
        self, cage_angles: Array, inner_angle, outer_angle, spin_angle
    ) -> ContactPerturbation:
        """[`bearingjax.internal.ContactPerturbation`][] at one instant.

        **Arguments:** `cage_angles` the ball azimuths `psi_j` (rad, shape `(balls,)`),
        `inner_angle`/`outer_angle` the race rotation angles `omega_r t`, `spin_angle`
        `omega_b t`.
        """
        on_inner = cage_angles - inner_angle
        on_outer = cage_angles - outer_angle
        w_i, w_o = self.balls.at(spin_angle)
        return ContactPerturbation(
            inner_radial=self.inner_radial.at(on_inner),
            outer_radial=self.outer_radial.at(on_outer),
            inner_axial=self.inner_axial.at(on_inner),
            outer_axial=self.outer_axial.at(on_outer),
            ball_inner=w_i,
            ball_outer=w_o,
            oversize=self.oversize,
        )


def paper_phase_convention(left: Waviness, right: Waviness) -> tuple[Waviness, Waviness]:
    """Section 3.1: "the radial and axial waviness at the left and right ball bearings have 0 and
    180 degree phase differences". Returns `(left, right')` where the right bearing's race
    waviness phases are set to the left's (radial, 0 deg) and the left's + pi (axial, 180 deg) for
    every order that both bearings share. Orders present in only one bearing are left as they
    are. An explicit helper, never a hidden default.
    """

    def align(r: RaceWaviness, l: RaceWaviness, shift):
        ph = list(np.asarray(r.phases))
        lo = list(l.orders)
        for i, o in enumerate(r.orders):
            if o in lo:
                ph[i] = float(l.phases[lo.index(o)]) + shift
        return RaceWaviness(r.orders, r.amplitudes, jnp.asarray(ph, float))

    new = Waviness(
        right.n_balls,
        inner_radial=align(right.inner_radial, left.inner_radial, 0.0),
        outer_radial=align(right.outer_radial, left.outer_radial, 0.0),
        inner_axial=align(right.inner_axial, left.inner_axial, np.pi),
        outer_axial=align(right.outer_axial, left.outer_axial, np.pi),
        balls=right.balls,
        oversize=right.oversize,
    )
    return left, new
