"""Rigid 5-DOF rotor on two or more bearings (Eqs 21-23): the spindle, its preloaded operating
point, stiffness by automatic differentiation, and natural frequencies with gyroscopic coupling.

Paper gaps resolved here (see README, "Paper errata"):

- **Inertia labels (Table 1 vs Eq 23).** Table 1 calls `3.985e-3 kg m^2` radial and
  `7.534e-3` polar, while Eq 23 multiplies the acceleration by `I_z` and the gyroscopic
  term by `I_r`. For a rotor at `Omega`, the rocking pair splits by
  `f_fwd - f_bwd = I_p Omega / (2 pi I_t)`: the paper's 745 - 657 = 88 Hz at 10000 rpm gives
  `I_p / I_t = 0.528 = 3.985 / 7.534`. So the *polar* inertia is 3.985e-3 and the
  *transverse* 7.534e-3: Eq 23 uses the numbers correctly and Table 1's labels are swapped.
  [`bearingjax.Rotor`][] takes `polar_inertia` and `transverse_inertia` by name.
- **Eq 23's first moment equation** reads `I_r Omega theta_x'` where the gyroscopic coupling
  must be `I_p Omega theta_y'` (angular momentum `H = I_p Omega n + I_t theta'`, with
  `n = (theta_y, -theta_x, 1)`); we use the latter.
- **Arrangement.** The paper does not state it. See `presets.jang_jeong_2004` for how the
  rocking frequencies decide it.
"""

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import BallState, context_from_bearing, solve_balls
from ._bearing import (
    ball_inputs,
    check_preload_mode,
    preload,
    preload_offset,
    preload_speed,
    race_speeds,
    rotor_load,
)
from ._checks import concrete, require, require_flag
from ._custom_types import Array
from ._geometry import BallBearing, as_float, real_field
from ._housing import check_housings, housed
from ._loads import check_loads, has_point_loads
from ._results import RESULTS, _item, first_failure, is_successful, raise_if_failed

ARRANGEMENTS = {
    # Contact-angle signs (s_left, s_right) for two bearings, left at smaller z.
    # Back-to-back ("O"): lines of action meet the axis outside the span.
    "back_to_back": (1.0, -1.0),
    # Face-to-face ("X"): lines of action meet the axis inside the span.
    "face_to_face": (-1.0, 1.0),
    # Tandem: both bearings take thrust in the same direction (needs an external axial load).
    "tandem": (1.0, 1.0),
}


class Rotor(eqx.Module):
    """Rigid rotor (Table 1), SI: mass (kg), transverse and polar inertia (kg m^2) about the
    mass centre."""

    mass: float | Array = real_field()
    transverse_inertia: float | Array = real_field()
    polar_inertia: float | Array = real_field()

    def __check_init__(self):
        require("mass (kg)", self.mass, 0.0)
        require("transverse_inertia (kg m^2)", self.transverse_inertia, 0.0)
        # 0 is allowed: a body that does not spin (the outer ring of the ISO 15242 rig).
        require("polar_inertia (kg m^2)", self.polar_inertia, 0.0, low_open=False)

    @property
    def mass_matrix(self) -> Array:
        """`diag(m, m, m, I_t, I_t)` for `q = (x, y, z, theta_x, theta_y)`."""
        m, it = self.mass, self.transverse_inertia
        return jnp.diag(jnp.array([m, m, m, it, it], dtype=float))

    def gyroscopic_matrix(self, speed) -> Array:
        """`G` of `M q'' + G q' + K q = 0` (Eq 23, corrected): `I_p Omega` couples the
        tilts."""
        g = self.polar_inertia * speed
        z = jnp.zeros((), dtype=float)
        row = lambda *v: jnp.stack([jnp.asarray(x, float) for x in v])  # noqa: E731
        return jnp.stack(
            [
                row(z, z, z, z, z),
                row(z, z, z, z, z),
                row(z, z, z, z, z),
                row(z, z, z, z, g),
                row(z, z, z, -g, z),
            ]
        )


class Spindle(eqx.Module):
    """A rigid rotor on one or more ball bearings, at one speed, with axial preload.

    **Fields:**

    - `rotor`: [`bearingjax.Rotor`][].
    - `bearings`: tuple of [`bearingjax.BallBearing`][], one per support.
    - `positions`: axial position of each bearing from the mass centre (m).
    - `contact_signs`: contact-angle sign of each bearing, `+1` or `-1` (static); see
      `ARRANGEMENTS` and [`bearingjax.Spindle.two_bearing`][].
    - `speed`: rotor speed `Omega` (rad/s).
    - `preload`: axial preload carried by every bearing (N). Where the contact signs do not
      cancel (a tandem pair, a single bearing) an external thrust holds it:
      [`bearingjax.Spindle.thrust`][].
    - `rotating`: `"inner"` (default, the paper) or `"outer"` ring on the rotor (static).
    - `preload_mode`: `"force"` (the offset is re-solved at the operating speed, a spring
      preload) or `"position"` (the offset that gives `preload` at rest is kept fixed).
    - `centrifugal`, `gyroscopic`: include F_c and M_G of the balls (static).
    - `loads`: external loads on the rotor, a tuple of [`bearingjax.PointLoad`][] (constant:
      gravity via [`bearingjax.gravity`][], a radial load) and [`bearingjax.Unbalance`][]
      (1x); default none (the paper). [`bearingjax.prepare`][] solves the static equilibrium
      under the point loads (`RotorModel.static_q`, where `simulate` starts); the
      frequency-domain paths (`linearise`, `spectral_model`) refuse a spindle with loads.
    - `contact_loss`: what a ball that loses a contact (touches one race or none) means
      (static). `"refuse"` (default): the point has no operating point, code `contact_lost`
      (the preload cannot carry the load). `"allow"`: it is physics, as under a radial load
      larger than the preload carries, where part of the balls unload (Stribeck's load
      zone). The static equilibrium (`prepare`, `natural_frequencies`,
      `spindle_operating_point(q="static")`) and `simulate` then succeed with the unloaded
      balls carrying no load, reported per ball (`OperatingPoint.unloaded`,
      `SimulationResult.min_contact_load` of 0). The frequency-domain paths still refuse
      points that unload a ball, whose linearisation does not hold there.
    - `housings`: the body each bearing's outer ring sits in, a tuple with one
      [`bearingjax.Housing`][] or None (fixed to ground, the paper) per bearing; default `()`,
      every outer ring fixed. The time solve and `natural_frequencies` model the bodies
      (see `bearingjax._housing`); the frequency-domain paths refuse them by name.
    """

    rotor: Rotor
    bearings: tuple
    positions: tuple = eqx.field(converter=lambda p: tuple(as_float(x) for x in p))
    contact_signs: tuple = eqx.field(static=True, converter=lambda s: tuple(float(x) for x in s))
    speed: float | Array = real_field()
    preload: float | Array = real_field()
    rotating: str = eqx.field(static=True, default="inner")
    preload_mode: str = eqx.field(static=True, default="force")
    centrifugal: bool = eqx.field(static=True, default=True)
    gyroscopic: bool = eqx.field(static=True, default=True)
    loads: tuple = eqx.field(default=(), converter=check_loads)
    contact_loss: str = eqx.field(static=True, default="refuse")
    housings: tuple = ()

    def __check_init__(self):
        if not isinstance(self.rotor, Rotor):
            raise ValueError(f"rotor must be a Rotor, got {type(self.rotor).__name__}")
        if not isinstance(self.bearings, tuple) or not all(
            isinstance(b, BallBearing) for b in self.bearings
        ):
            raise ValueError("bearings must be a tuple of BallBearing")
        require_flag("centrifugal", self.centrifugal)
        require_flag("gyroscopic", self.gyroscopic)
        for k, p in enumerate(self.positions):
            require(f"positions[{k}] (m)", p)
        n = len(self.bearings)
        if n < 1:
            raise ValueError("bearings: give one or more")
        if len(self.positions) != n or len(self.contact_signs) != n:
            raise ValueError(
                f"positions ({len(self.positions)}) and contact_signs "
                f"({len(self.contact_signs)}) must have one entry per bearing ({n})"
            )
        for s in self.contact_signs:
            if s not in (1.0, -1.0):
                raise ValueError(f"contact_signs must be +1 or -1, got {s!r}")
        if self.rotating not in ("inner", "outer"):
            raise ValueError(f"rotating must be 'inner' or 'outer', got {self.rotating!r}")
        check_preload_mode(self.preload_mode)
        check_contact_loss(self.contact_loss)
        check_housings(self.housings, n, self.rotating)
        require("speed (rad/s)", self.speed, 0.0, low_open=False)
        require("preload (N)", self.preload, 0.0)
        ps = [concrete(p) for p in self.positions]
        if None not in ps and len(set(ps)) != len(ps):
            raise ValueError(f"positions must be distinct, got {ps}")

    @classmethod
    def two_bearing(
        cls,
        rotor: Rotor,
        bearing: BallBearing,
        span: float,
        preload: float,
        speed_rpm: float,
        arrangement: str = "face_to_face",
        **kwargs,
    ) -> "Spindle":
        """Two identical bearings at `-span/2` and `+span/2` around the mass centre.

        **Arguments:** `span` (m), `preload` (N), `speed_rpm` (rev/min), `arrangement` one of
        `"back_to_back"`, `"face_to_face"`; other keywords go to the fields.
        """
        if arrangement not in ("back_to_back", "face_to_face"):
            raise ValueError(
                f"arrangement must be 'back_to_back' or 'face_to_face' for a preloaded pair, "
                f"got {arrangement!r}"
            )
        require("span (m)", span, 0.0)
        return cls(
            rotor=rotor,
            bearings=(bearing, bearing),
            positions=(-0.5 * span, 0.5 * span),
            contact_signs=ARRANGEMENTS[arrangement],
            speed=speed_rpm * 2.0 * np.pi / 60.0,
            preload=preload,
            **kwargs,
        )

    @property
    def race_speeds(self):
        """(inner, outer) race speeds (rad/s)."""
        return race_speeds(self.speed, self.rotating)

    def axial_offsets(self, throw: bool = True) -> tuple:
        """Preload compression of each bearing (m): an implicit function of the inputs.

        `throw=True` raises [`bearingjax.SolverError`][] (under `jit` at run time) if a
        preload cannot be carried or solved; `throw=False` gives NaN there (use
        `check_spindle` for the reasons)."""
        speed = preload_speed(self.speed, self.preload_mode)  # the offsets only: no guesses
        return tuple(
            preload_offset(
                b,
                self.preload,
                speed,
                self.rotating,
                self.centrifugal,
                self.gyroscopic,
                throw=throw,
            )
            for b in self.bearings
        )

    @property
    def thrust(self) -> Array:
        """The constant axial force (N) on the rotor that holds every bearing at `preload`:
        `preload * sum(contact_signs)`, zero where the bearings oppose each other (as many
        `+1` as `-1`, the paper). Where they do not, a tandem pair or a single bearing (the
        ISO 15242 rig, [`bearingjax.presets.iso15242_rig`][]), an external thrust carries the
        preload: a constant axial force on the rotor's axis (a spring or dead-weight load,
        as on the rig), added to the equations of motion (and to [`bearingjax.PointLoad`][]s,
        if any)."""
        return jnp.asarray(self.preload, float) * float(sum(self.contact_signs))

    def with_speed_rpm(self, speed_rpm) -> "Spindle":
        """The same spindle at another speed (rev/min)."""
        return eqx.tree_at(lambda s: s.speed, self, as_float(speed_rpm * 2.0 * np.pi / 60.0))


CONTACT_LOSSES = ("refuse", "allow")


def check_contact_loss(contact_loss) -> str:
    """`contact_loss` if it is one of `CONTACT_LOSSES`, else ValueError naming them."""
    if contact_loss not in CONTACT_LOSSES:
        raise ValueError(f"contact_loss must be one of {CONTACT_LOSSES}, got {contact_loss!r}")
    return contact_loss


def ball_azimuths(n_balls: int, cage_angle=0.0):
    """`(cos psi_j, sin psi_j)` of `psi_j = cage_angle + 2 pi (j-1)/Z`."""
    psi = cage_angle + (2.0 * jnp.pi / n_balls) * jnp.arange(n_balls, dtype=float)
    return jnp.cos(psi), jnp.sin(psi)


def bearing_loads(
    spindle: Spindle, q: Array, offsets=None, cage_angles=None, perturbations=None, guesses=None
):
    """Loads of every bearing on the rotor at displacement `q` (Eqs 10-22).

    **Arguments:**

    - `q`: rotor displacement `(x, y, z, theta_x, theta_y)` (m, rad), shape `(5,)`.
    - `offsets`: preload offsets (default: [`bearingjax.Spindle.axial_offsets`][]).
    - `cage_angles`: azimuth of ball 1 in each bearing (rad), default 0.
    - `perturbations`: per bearing [`bearingjax.internal.ContactPerturbation`][] or None.
    - `guesses`: per bearing `(x_r, x_z)` (m) starting the ball solves (broadcast over the
      balls); default: the centred equilibrium of the preload solve when `offsets` is None,
      else `initial_guess`. At light preload and speed one groove
      geometry can hold two ball equilibria; starting from the preload's picks the operating
      point's.

    **Returns:** `(loads, balls)`: `loads` of shape `(bearings, 5)` with
    `(F_x, F_y, F_z, M_x, M_y)` on the rotor (N, N m), and a tuple of
    [`bearingjax.internal.BallState`][].
    """
    q = jnp.asarray(q, float)
    offsets, guesses = _given_or_preload_offsets(spindle, offsets, guesses)
    # One compiled program per structure: called eagerly the nested Newton loops dispatch op
    # by op (20 s for the paper's spindle).
    return _bearing_loads_jit(spindle, q, offsets, cage_angles, perturbations, guesses)


def _bearing_loads(spindle, q, offsets, cage_angles=None, perturbations=None, guesses=None):
    """Traceable body of [`bearingjax.bearing_loads`][] (offsets given)."""
    wi, wo = spindle.race_speeds
    loads, states = [], []
    for k, b in enumerate(spindle.bearings):
        cang = 0.0 if cage_angles is None else cage_angles[k]
        c, s = ball_azimuths(b.n_balls, cang)
        kw = (
            {}
            if perturbations is None or perturbations[k] is None
            else {"perturbation": perturbations[k]}
        )
        inp = ball_inputs(
            b,
            q,
            c,
            s,
            spindle.positions[k],
            spindle.contact_signs[k],
            offsets[k],
            rotating=spindle.rotating,
            **kw,
        )
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        guess = (
            None
            if guesses is None
            else tuple(jnp.broadcast_to(g, jnp.shape(c)) for g in guesses[k])
        )
        balls = solve_balls(inp, ctx, guess=guess)
        loads.append(
            rotor_load(
                b,
                balls,
                c,
                s,
                spindle.positions[k],
                spindle.contact_signs[k],
                offsets[k],
                spindle.rotating,
            )
        )
        states.append(balls)
    return jnp.stack(loads), tuple(states)


_bearing_loads_jit = eqx.filter_jit(_bearing_loads)


def combine_results(*results):
    """The first failure among result codes (in the order given), elementwise."""
    ok = RESULTS.successful._value
    value = jnp.asarray(ok)
    for res in reversed(results):
        value = jnp.where(res._value != ok, res._value, value)
    return _item(value)


def ball_result(balls: BallState, batch_ndim: int = 1, contact_loss: str = "refuse"):
    """Code of a set of solved balls (the last `batch_ndim` axes are the balls):
    `ball_equilibrium_not_converged` if a force balance failed, else `contact_lost` if a
    converged ball touches only one race (or none; not with `contact_loss="allow"`), else
    `nonfinite_value` if a value is NaN/inf."""
    axes = tuple(range(-batch_ndim, 0))
    finite = (
        jnp.isfinite(balls.inner_force)
        & jnp.isfinite(balls.outer_force)
        & jnp.isfinite(balls.cage_speed)
    )
    return first_failure(
        (~jnp.all(balls.converged, axis=axes), RESULTS.ball_equilibrium_not_converged),
        (
            ~jnp.all(balls.loaded, axis=axes) & (contact_loss == "refuse"),
            RESULTS.contact_lost,
        ),
        (~jnp.all(finite, axis=axes), RESULTS.nonfinite_value),
    )


class SpindleEquilibrium(eqx.Module):
    """Result of `check_spindle`: preload offsets (m), ball states, one code per
    bearing (`results`) and the spindle's code (`result`, the first failing bearing's)."""

    offsets: tuple
    balls: tuple
    results: tuple
    guesses: tuple | None = None  # centred ball positions of the preload solve, per bearing

    @property
    def result(self):
        return combine_results(*self.results)

    @property
    def success(self):
        return is_successful(self.result)


def check_spindle(spindle: "Spindle", q=None, offsets=None) -> SpindleEquilibrium:
    """THE equilibrium check of a spindle ("is there an operating point, and if not, why"),
    shared by [`bearingjax.spindle_operating_point`][], [`bearingjax.natural_frequencies`][],
    [`bearingjax.campbell`][] and [`bearingjax.prepare`][]. Traceable (`jit`/`vmap`/`grad`), never
    raises.

    Solves every bearing's preload (unless `offsets` are given) and the ball equilibrium at
    rotor displacement `q` (default centred). Per bearing: the preload's code
    (`preload_not_carried`, `preload_not_converged`, `ball_equilibrium_not_converged`),
    else `ball_result` of its balls (`ball_equilibrium_not_converged`,
    `contact_lost`, `nonfinite_value`).
    """
    q = jnp.zeros(5) if q is None else jnp.asarray(q, float)
    if offsets is None:
        offsets, guesses, pre_results = _offsets_and_guesses(spindle)
    else:
        offsets = tuple(jnp.asarray(e, float) for e in offsets)
        guesses = None
        pre_results = [first_failure((~jnp.isfinite(e), RESULTS.nonfinite_value)) for e in offsets]
    _, states = _bearing_loads(spindle, q, offsets, guesses=guesses)
    results = tuple(
        combine_results(p, ball_result(s, contact_loss=spindle.contact_loss))
        for p, s in zip(pre_results, states)
    )
    return SpindleEquilibrium(offsets=offsets, balls=states, results=results, guesses=guesses)


@eqx.filter_jit
def _check_jit(spindle, offsets):
    return check_spindle(spindle, None, offsets)


def _offsets_and_guesses(spindle):
    """Preload offsets, centred ball positions and codes of every bearing (traceable)."""
    pre = [
        preload(
            b,
            spindle.preload,
            spindle.speed,
            spindle.rotating,
            spindle.centrifugal,
            spindle.gyroscopic,
            spindle.preload_mode,
        )
        for b in spindle.bearings
    ]
    return tuple(p[0] for p in pre), tuple(p[2] for p in pre), tuple(p[1] for p in pre)


_offsets_jit = eqx.filter_jit(_offsets_and_guesses)


def _given_or_preload_offsets(spindle, offsets, guesses):
    """`offsets` as arrays, or, when None, the preload's (one compiled solve; a failed preload
    raises SolverError outside jit, eqx.error_if inside) with its centred ball guesses."""
    if offsets is not None:
        return tuple(jnp.asarray(e, float) for e in offsets), guesses
    offsets, guesses, pre = _offsets_jit(spindle)
    return tuple(raise_if_failed(r, "preload", e) for e, r in zip(offsets, pre)), guesses


@eqx.filter_jit
def _stiffness_jit(spindle, q, offsets, guesses=None, cage_angles=None):
    def loads(q_):
        return _bearing_loads(spindle, q_, offsets, cage_angles=cage_angles, guesses=guesses)[0]

    return -jax.jacfwd(loads)(q)


# Cage angles over one ball pitch at which a loaded spindle's stiffness is averaged.
_PITCH_SAMPLES = 8


def _loaded_stiffness(spindle, offsets, guesses):
    """`(K, q, variation, result)`: the rotor stiffness about the static equilibrium under the
    spindle's point loads, averaged over the cage angle (8 angles over one ball pitch: a radial
    load makes it vary at `Z f_c`), with `variation = max_theta |K(theta) - K| / max |K|`."""
    from ._model import prepare  # deferred: the static solve is the time solve's

    model = prepare(spindle, throw=False)
    q = model.static_q
    ks = []
    for m in range(_PITCH_SAMPLES):
        angles = tuple(
            jnp.asarray(2.0 * jnp.pi * m / (_PITCH_SAMPLES * b.n_balls)) for b in spindle.bearings
        )
        ks.append(np.asarray(_stiffness_jit(spindle, q, offsets, guesses, angles).sum(axis=0)))
    ks = np.stack(ks)
    k = ks.mean(axis=0)
    variation = float(np.max(np.abs(ks - k)) / np.max(np.abs(k)))
    return k, np.asarray(q), variation, model.result


def bearing_stiffness(spindle: Spindle, q=None, offsets=None, guesses=None) -> Array:
    """5x5 stiffness of each bearing, `K_k = -d(load on rotor)/dq`, by forward-mode AD
    through the implicit ball equilibrium (not finite differences).

    **Returns:** shape `(bearings, 5, 5)` (N/m, N/rad, N m/m, N m/rad).
    """
    q = jnp.zeros(5) if q is None else jnp.asarray(q, float)
    offsets, guesses = _given_or_preload_offsets(spindle, offsets, guesses)
    return _stiffness_jit(spindle, q, offsets, guesses)


def rotor_stiffness(spindle: Spindle, q=None, offsets=None, guesses=None) -> Array:
    """Sum of the bearing stiffnesses (5x5) seen by the rotor. `guesses`: per bearing
    `(x_r, x_z)` starting the ball solves (see [`bearingjax.bearing_loads`][]; with `offsets` from
    `check_spindle`, pass its `guesses` too)."""
    return bearing_stiffness(spindle, q, offsets, guesses).sum(axis=0)


@dataclass(frozen=True)
class NaturalMode:
    """A natural mode of the rotor: frequency (Hz), `kind` ("rocking", "radial", "axial"),
    `whirl` ("forward", "backward" or "" when not applicable/degenerate), its multiplicity, and
    the complex mode shape over `(x, y, z, theta_x, theta_y)` (then each housing's `(x, y, z)`
    for a spindle with housings)."""

    frequency: float
    kind: str
    whirl: str
    multiplicity: int
    shape: np.ndarray

    @property
    def name(self) -> str:
        return f"{self.whirl} {self.kind}".strip()


# |signed circularity| of a mode's orbit, 2 Im(conj(x) y) / (|x|^2 + |y|^2), below which it
# is a straight line (no forward or backward whirl).
_LINEAR_ORBIT = 0.05


def _modes_from_matrices(m, g, k, speed, length):
    m, g, k = (np.asarray(a, float) for a in (m, g, k))
    n = m.shape[0]
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ k, -minv @ g]])
    lam, vec = np.linalg.eig(a)
    keep = lam.imag > 1e-6
    lam, vec = lam[keep], vec[:n, keep]
    order = np.argsort(lam.imag)
    lam, vec = lam[order], vec[:, order]
    freqs = lam.imag / (2 * np.pi)
    modes = []
    used = np.zeros(len(freqs), bool)
    for i, f in enumerate(freqs):
        if used[i]:
            continue
        v = vec[:, i]
        # Energy-like weights: translations in m, tilts scaled by the characteristic length;
        # housing translations (coordinates 5 on) in m.
        w = np.abs(v) ** 2 * np.array([1, 1, 1, length**2, length**2] + [1] * (n - 5))
        parts = {"radial": w[0] + w[1], "axial": w[2], "rocking": w[3] + w[4]}
        if n > 5:
            parts["housing"] = float(np.sum(w[5:]))
        kind = max(parts, key=parts.get)
        close = [
            j for j in range(i, len(freqs)) if not used[j] and abs(freqs[j] - f) <= 1e-6 * max(f, 1)
        ]
        mult = len(close)
        for j in close:
            used[j] = True
        whirl = ""
        if kind not in ("axial", "housing") and mult == 1 and speed != 0:
            if kind == "radial":
                cx, cy = v[0], v[1]
            else:  # shaft direction n = (theta_y, -theta_x)
                cx, cy = v[4], -v[3]
            # x = Re(cx e^{i w t}), y = Re(cy e^{i w t}); counter-clockwise (with +Omega) if
            # Im(conj(cx) cy) < 0. A (nearly) straight orbit has no whirl direction: the
            # radial modes of a radially loaded spindle move along and across the load.
            circ = -2.0 * np.imag(np.conj(cx) * cy) / max(abs(cx) ** 2 + abs(cy) ** 2, 1e-300)
            if abs(circ) >= _LINEAR_ORBIT:
                whirl = "forward" if (circ > 0) == (speed > 0) else "backward"
        modes.append(NaturalMode(float(f), kind, whirl, mult, v))
    return modes


class NaturalModes(list):
    """List of [`bearingjax.NaturalMode`][] with the equilibrium's `result` code (empty on
    failure). For a spindle with point loads, `static_q` is the static displacement the modes
    are about and `stiffness_variation` the largest change of the stiffness with the cage angle
    relative to its mean (None without loads)."""

    result: RESULTS = RESULTS.successful
    static_q: np.ndarray | None = None
    stiffness_variation: float | None = None

    @property
    def success(self) -> bool:
        return bool(is_successful(self.result))


def natural_frequencies(spindle: Spindle, offsets=None, *, throw: bool = True) -> NaturalModes:
    """Natural modes of the spindle about its preloaded operating point, with gyroscopic
    coupling (Eq 23 linearised: `M q'' + G q' + K q = 0`, K by AD).

    **Returns:** a `NaturalModes` list of [`bearingjax.NaturalMode`][], ascending in
    frequency; degenerate pairs (the radial translation of an axisymmetric spindle) appear once
    with `multiplicity=2`. The paper quotes 657 (backward rocking), 745 (forward rocking),
    2361 (radial) and 3073 Hz (axial) at 10000 rpm. Its `result` is the code of
    `check_spindle`.

    **Point loads** (`spindle.loads`): the modes are about the static equilibrium under them
    (`static_q`, as [`bearingjax.prepare`][] solves it), with the stiffness there averaged over
    the cage angle; Hertz stiffening raises the frequencies and a radial load splits the
    radial and rocking pairs. `stiffness_variation` says how much the stiffness varies with
    the cage angle (the varying compliance), about which the modes are an average.
    Unbalances do not change them. `offsets` cannot be given with point loads.

    **Housings** (`spindle.housings`): the modes of rotor and housing bodies together
    ([`bearingjax.internal.housed_matrices`][]), each shape over `(x, y, z, theta_x, theta_y)`
    and then each housing's `(x, y, z)`; a mode whose housing motion dominates has kind
    `"housing"`. A rigid housing (`k_h -> inf`) gives the fixed-ring modes back.

    **Raises:** with `throw=True`, [`bearingjax.SolverError`][] naming the reason when the
    spindle has no operating point (e.g. `contact_lost`, also where a point load unloads a
    ball); with `throw=False` the list is empty there and `result` holds the code.
    """
    require_flag("throw", throw)
    if not isinstance(spindle, Spindle):
        raise ValueError(f"spindle must be a Spindle, got {type(spindle).__name__}")
    loaded = has_point_loads(spindle.loads)
    if loaded and offsets is not None:
        raise ValueError(
            "offsets cannot be given for a spindle with point loads (spindle.loads): its "
            "modes are about the static equilibrium that prepare solves with the preload offsets"
        )
    eq = _check_jit(spindle, None if offsets is None else tuple(offsets))
    result = eq.result
    k = static_q = variation = None
    m = spindle.rotor.mass_matrix
    g = spindle.rotor.gyroscopic_matrix(spindle.speed)
    if bool(is_successful(result)) and housed(spindle):
        if offsets is not None:
            raise ValueError("offsets cannot be given for a spindle with housings")
        from ._housing import housed_matrices  # built on the time solve's load function

        m, g, k, static_q, variation, result = housed_matrices(spindle)
    elif bool(is_successful(result)) and loaded:
        k, static_q, variation, result = _loaded_stiffness(spindle, eq.offsets, eq.guesses)
    elif bool(is_successful(result)):
        k = np.asarray(_stiffness_jit(spindle, jnp.zeros(5), eq.offsets, eq.guesses).sum(axis=0))
    if k is not None and bool(is_successful(result)) and not np.all(np.isfinite(k)):
        result = RESULTS.nonfinite_value
    if throw:
        raise_if_failed(result, "natural_frequencies")
    out = NaturalModes()
    out.result = result
    out.static_q, out.stiffness_variation = static_q, variation
    if k is None or not bool(is_successful(result)):
        return out
    span = max(float(p) for p in spindle.positions) - min(float(p) for p in spindle.positions)
    out.extend(_modes_from_matrices(m, g, k, float(spindle.speed), 0.5 * span))
    return out


def campbell(spindle: Spindle, speeds_rpm, *, throw: bool = True) -> dict:
    """Natural frequencies over speed (the Campbell diagram's data).

    **Returns:** `{"speed_rpm": array, mode name: array of Hz}` with the operating point
    (preload offsets, contact angles, stiffness) recomputed at every speed. `throw=True`
    raises [`bearingjax.SolverError`][] naming the speed and the reason where there is no
    operating point; with `throw=False` such a speed gives NaN for every mode and the dict
    has one more key, `"result"`: a tuple of codes, one per speed.
    """
    require_flag("throw", throw)
    speeds = [float(n) for n in np.atleast_1d(np.asarray(speeds_rpm, float))]
    for n in speeds:
        require("speeds_rpm", n, 0.0, low_open=False)
    per_speed, results = [], []
    for n in speeds:
        modes = natural_frequencies(spindle.with_speed_rpm(n), throw=False)
        if throw and not modes.success:
            raise_if_failed(modes.result, f"campbell at {n:g} rpm")
        per_speed.append({m.name: m.frequency for m in modes})
        results.append(modes.result)
    names = []
    for d in per_speed:
        names += [k for k in d if k not in names]
    out: dict = {"speed_rpm": np.asarray(speeds)}
    for name in names:
        out[name] = np.asarray([d.get(name, np.nan) for d in per_speed])
    if not throw:
        out["result"] = tuple(results)
    return out
