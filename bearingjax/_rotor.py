"""Rigid 5-DOF rotor on two or more bearings (Eqs 21-23): the spindle, its preloaded operating
point, stiffness by automatic differentiation, and natural frequencies with gyroscopic coupling.

Paper gaps resolved here (see README, "Paper errata"):

- **Inertia labels (Table 1 vs Eq 23).** Table 1 calls ``3.985e-3 kg m^2`` radial and
  ``7.534e-3`` polar, while Eq 23 multiplies the acceleration by ``I_z`` and the gyroscopic
  term by ``I_r``. For a rotor at ``Omega``, the rocking pair splits by
  ``f_fwd - f_bwd = I_p Omega / (2 pi I_t)``: the paper's 745 - 657 = 88 Hz at 10000 rpm gives
  ``I_p / I_t = 0.528 = 3.985 / 7.534``. So the *polar* inertia is 3.985e-3 and the
  *transverse* 7.534e-3: Eq 23 uses the numbers correctly and Table 1's labels are swapped.
  :class:`Rotor` takes ``polar_inertia`` and ``transverse_inertia`` by name.
- **Eq 23's first moment equation** reads ``I_r Omega theta_x'`` where the gyroscopic coupling
  must be ``I_p Omega theta_y'`` (angular momentum ``H = I_p Omega n + I_t theta'``, with
  ``n = (theta_y, -theta_x, 1)``); we use the latter.
- **Arrangement.** The paper does not state it. See ``presets.jang_jeong_2004`` for how the
  rocking frequencies decide it.
"""

from dataclasses import dataclass

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import context_from_bearing, solve_balls
from ._bearing import ball_inputs, preload_offset, race_speeds, rotor_load
from ._custom_types import Array
from ._geometry import BallBearing, _concrete, _require, as_float, real_field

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
        _require("mass (kg)", self.mass, 0.0)
        _require("transverse_inertia (kg m^2)", self.transverse_inertia, 0.0)
        _require("polar_inertia (kg m^2)", self.polar_inertia, 0.0)

    @property
    def mass_matrix(self) -> Array:
        """``diag(m, m, m, I_t, I_t)`` for ``q = (x, y, z, theta_x, theta_y)``."""
        m, it = self.mass, self.transverse_inertia
        return jnp.diag(jnp.array([m, m, m, it, it], dtype=float))

    def gyroscopic_matrix(self, speed) -> Array:
        """``G`` of ``M q'' + G q' + K q = 0`` (Eq 23, corrected): ``I_p Omega`` couples the tilts."""
        g = self.polar_inertia * speed
        z = jnp.zeros((), dtype=float)
        row = lambda *v: jnp.stack([jnp.asarray(x, float) for x in v])  # noqa: E731
        return jnp.stack(
            [row(z, z, z, z, z), row(z, z, z, z, z), row(z, z, z, z, z),
             row(z, z, z, z, g), row(z, z, z, -g, z)]
        )


class Spindle(eqx.Module):
    """A rigid rotor on two or more ball bearings, at one speed, with axial preload.

    **Fields:**
    - `rotor`: :class:`Rotor`.
    - `bearings`: tuple of :class:`~bearingjax.BallBearing`, one per support.
    - `positions`: axial position of each bearing from the mass centre (m).
    - `contact_signs`: contact-angle sign of each bearing, ``+1`` or ``-1`` (static); see
      ``ARRANGEMENTS`` and :meth:`two_bearing`.
    - `speed`: rotor speed ``Omega`` (rad/s).
    - `preload`: axial preload carried by every bearing (N).
    - `rotating`: ``"inner"`` (default, the paper) or ``"outer"`` ring on the rotor (static).
    - `preload_mode`: ``"force"`` (the offset is re-solved at the operating speed, a spring
      preload) or ``"position"`` (the offset that gives `preload` at rest is kept fixed).
    - `centrifugal`, `gyroscopic`: include F_c and M_G of the balls (static).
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

    def __check_init__(self):
        n = len(self.bearings)
        if n < 2:
            raise ValueError(f"bearings: a rigid 5-DOF rotor needs two or more, got {n}")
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
        if self.preload_mode not in ("force", "position"):
            raise ValueError(f"preload_mode must be 'force' or 'position', got {self.preload_mode!r}")
        if sum(self.contact_signs) != 0:
            raise ValueError(
                "contact_signs: with preload only (no external axial load) the bearings must "
                "oppose each other axially (as many +1 as -1)"
            )
        _require("speed (rad/s)", self.speed, 0.0, low_open=False)
        _require("preload (N)", self.preload, 0.0)
        ps = [_concrete(p) for p in self.positions]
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
        """Two identical bearings at ``-span/2`` and ``+span/2`` around the mass centre.

        **Arguments:** `span` (m), `preload` (N), `speed_rpm` (rev/min), `arrangement` one of
        ``"back_to_back"``, ``"face_to_face"``; other keywords go to the fields.
        """
        if arrangement not in ("back_to_back", "face_to_face"):
            raise ValueError(
                f"arrangement must be 'back_to_back' or 'face_to_face' for a preloaded pair, "
                f"got {arrangement!r}"
            )
        _require("span (m)", span, 0.0)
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

    def axial_offsets(self) -> tuple:
        """Preload compression of each bearing (m): an implicit function of the inputs."""
        speed = self.speed if self.preload_mode == "force" else 0.0 * self.speed
        return tuple(
            preload_offset(b, self.preload, speed, self.rotating, self.centrifugal, self.gyroscopic)
            for b in self.bearings
        )

    def with_speed_rpm(self, speed_rpm) -> "Spindle":
        """The same spindle at another speed (rev/min)."""
        return eqx.tree_at(lambda s: s.speed, self, as_float(speed_rpm * 2.0 * np.pi / 60.0))


def ball_azimuths(n_balls: int, cage_angle=0.0):
    """``(cos psi_j, sin psi_j)`` of ``psi_j = cage_angle + 2 pi (j-1)/Z``."""
    psi = cage_angle + (2.0 * jnp.pi / n_balls) * jnp.arange(n_balls, dtype=float)
    return jnp.cos(psi), jnp.sin(psi)


def bearing_loads(spindle: Spindle, q: Array, offsets=None, cage_angles=None, perturbations=None):
    """Loads of every bearing on the rotor at displacement `q` (Eqs 10-22).

    **Arguments:**
    - `q`: rotor displacement ``(x, y, z, theta_x, theta_y)`` (m, rad), shape ``(5,)``.
    - `offsets`: preload offsets (default: :meth:`Spindle.axial_offsets`).
    - `cage_angles`: azimuth of ball 1 in each bearing (rad), default 0.
    - `perturbations`: per bearing :class:`~bearingjax._bearing.ContactPerturbation` or None.

    **Returns:** ``(loads, balls)``: ``loads`` of shape ``(bearings, 5)`` with
    ``(F_x, F_y, F_z, M_x, M_y)`` on the rotor (N, N m), and a tuple of :class:`BallState`.
    """
    offsets = spindle.axial_offsets() if offsets is None else offsets
    wi, wo = spindle.race_speeds
    loads, states = [], []
    for k, b in enumerate(spindle.bearings):
        cang = 0.0 if cage_angles is None else cage_angles[k]
        c, s = ball_azimuths(b.n_balls, cang)
        kw = {} if perturbations is None or perturbations[k] is None else {
            "perturbation": perturbations[k]
        }
        inp = ball_inputs(
            b, q, c, s, spindle.positions[k], spindle.contact_signs[k], offsets[k],
            rotating=spindle.rotating, **kw,
        )
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        balls = solve_balls(inp, ctx)
        loads.append(
            rotor_load(b, balls, c, s, spindle.positions[k], spindle.contact_signs[k],
                       offsets[k], spindle.rotating)
        )
        states.append(balls)
    return jnp.stack(loads), tuple(states)


@eqx.filter_jit
def _stiffness_jit(spindle, q, offsets):
    jac = jax.jacfwd(lambda q_: bearing_loads(spindle, q_, offsets)[0])(q)  # (k, 5, 5)
    return -jac


def bearing_stiffness(spindle: Spindle, q=None, offsets=None) -> Array:
    """5x5 stiffness of each bearing, ``K_k = -d(load on rotor)/dq``, by forward-mode AD
    through the implicit ball equilibrium (not finite differences).

    **Returns:** shape ``(bearings, 5, 5)`` (N/m, N/rad, N m/m, N m/rad).
    """
    q = jnp.zeros(5) if q is None else jnp.asarray(q, float)
    offsets = _offsets_jit(spindle) if offsets is None else offsets
    return _stiffness_jit(spindle, q, tuple(jnp.asarray(e, float) for e in offsets))


@eqx.filter_jit
def _offsets_jit(spindle):
    return spindle.axial_offsets()


def rotor_stiffness(spindle: Spindle, q=None, offsets=None) -> Array:
    """Sum of the bearing stiffnesses (5x5) seen by the rotor."""
    return bearing_stiffness(spindle, q, offsets).sum(axis=0)


@dataclass(frozen=True)
class NaturalMode:
    """A natural mode of the rotor: frequency (Hz), `kind` ("rocking", "radial", "axial"),
    `whirl` ("forward", "backward" or "" when not applicable/degenerate), its multiplicity, and
    the complex mode shape over ``(x, y, z, theta_x, theta_y)``."""

    frequency: float
    kind: str
    whirl: str
    multiplicity: int
    shape: np.ndarray

    @property
    def name(self) -> str:
        return f"{self.whirl} {self.kind}".strip()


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
        # Energy-like weights: translations in m, tilts scaled by the characteristic length.
        w = np.abs(v) ** 2 * np.array([1, 1, 1, length**2, length**2])
        parts = {"radial": w[0] + w[1], "axial": w[2], "rocking": w[3] + w[4]}
        kind = max(parts, key=parts.get)
        close = [j for j in range(i, len(freqs)) if not used[j] and abs(freqs[j] - f) <= 1e-6 * max(f, 1)]
        mult = len(close)
        for j in close:
            used[j] = True
        whirl = ""
        if kind != "axial" and mult == 1 and speed != 0:
            if kind == "radial":
                cx, cy = v[0], v[1]
            else:  # shaft direction n = (theta_y, -theta_x)
                cx, cy = v[4], -v[3]
            # x = Re(cx e^{i w t}), y = Re(cy e^{i w t}); counter-clockwise (with +Omega) if
            # Im(conj(cx) cy) < 0.
            ccw = np.imag(np.conj(cx) * cy) < 0
            whirl = "forward" if ccw == (speed > 0) else "backward"
        modes.append(NaturalMode(float(f), kind, whirl, mult, v))
    return modes


def natural_frequencies(spindle: Spindle, offsets=None) -> list:
    """Natural modes of the spindle about its preloaded operating point, with gyroscopic
    coupling (Eq 23 linearised: ``M q'' + G q' + K q = 0``, K by AD).

    **Returns:** a list of :class:`NaturalMode`, ascending in frequency; degenerate pairs (the
    radial translation of an axisymmetric spindle) appear once with ``multiplicity=2``. The
    paper quotes 657 (backward rocking), 745 (forward rocking), 2361 (radial) and 3073 Hz
    (axial) at 10000 rpm.
    """
    k = rotor_stiffness(spindle, offsets=offsets)
    m = spindle.rotor.mass_matrix
    g = spindle.rotor.gyroscopic_matrix(spindle.speed)
    span = max(float(p) for p in spindle.positions) - min(float(p) for p in spindle.positions)
    return _modes_from_matrices(m, g, k, float(spindle.speed), 0.5 * span)


def campbell(spindle: Spindle, speeds_rpm) -> dict:
    """Natural frequencies over speed (the Campbell diagram's data).

    **Returns:** ``{"speed_rpm": array, mode name: array of Hz}`` with the operating point (preload
    offsets, contact angles, stiffness) recomputed at every speed.
    """
    out: dict = {"speed_rpm": np.asarray(speeds_rpm, float)}
    for n in speeds_rpm:
        for mode in natural_frequencies(spindle.with_speed_rpm(float(n))):
            out.setdefault(mode.name, []).append(mode.frequency)
    return {k: np.asarray(v) for k, v in out.items()}



