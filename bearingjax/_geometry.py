"""Bearing geometry and material (paper Table 2), SI units inside, millimetres at the edge."""

import math
import numbers

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._ball import check_race_control
from ._checks import concrete, require
from ._custom_types import Scalar
from ._hertz import hertz_constant, race_curvatures


def as_float(x):
    """Field converter: numbers become float64 JAX arrays (so that `eqx.filter_jit` traces
    them instead of baking them in as constants); arrays and tracers pass through."""
    if isinstance(x, numbers.Real) and not isinstance(x, (bool, np.bool_)):
        return jnp.asarray(x, dtype=float)
    return x


def _as_count(x):
    """Field converter for a count: numpy integers become `int`; anything else is left for
    the check to refuse (a float such as 16.5, a bool)."""
    if isinstance(x, np.integer):
        return int(x)
    return x


def real_field(**kw):
    return eqx.field(converter=as_float, **kw)


class Material(eqx.Module):
    """Elastic material of balls and races (one material for both).

    The paper gives no material; the default is bearing steel (AISI 52100):
    `E = 208 GPa`, `nu = 0.3`, `rho = 7850 kg/m^3`. This is an assumption.
    """

    youngs_modulus: float | Scalar = real_field(default=208e9)
    poisson_ratio: float | Scalar = real_field(default=0.3)
    density: float | Scalar = real_field(default=7850.0)

    def __check_init__(self):
        require("youngs_modulus (Pa)", self.youngs_modulus, 0.0)
        require("poisson_ratio", self.poisson_ratio, -1.0, 0.5)
        require("density (kg/m^3)", self.density, 0.0)

    @property
    def contact_modulus(self) -> Scalar:
        """`E' = E/(1-nu^2)` (Pa), the Hertz contact modulus of two bodies of this material."""
        return self.youngs_modulus / (1.0 - self.poisson_ratio**2)


class BallBearing(eqx.Module):
    """An angular-contact (or deep-groove) ball bearing, SI units.

    **Fields:**

    - `n_balls`: number of balls `Z` (static).
    - `ball_diameter`: `D` (m).
    - `pitch_diameter`: free pitch diameter `d_m'` (m).
    - `inner_groove_radius`, `outer_groove_radius`: `r_i`, `r_o` (m), each `> D/2`.
    - `diametral_clearance`: `P_d` (m), `0 <= P_d < 2 (r_i + r_o - D)`.
    - `material`: [`bearingjax.Material`][] (bearing steel by default).
    - `race_control`: `"outer"` (default, the paper's Eq 20: the ball does not spin about the
      outer contact normal) or `"inner"` (no spin at the inner contact; Harris's other
      hypothesis, closer to some high-speed and lubrication regimes). Static. It sets the
      ball's spin axis `zeta` and the contact at which the friction `2 M_G / D` that balances
      the gyroscopic moment acts, and so the contact angles, `f_c` and `f_b` at speed
      (`bearingjax.internal.BallContext`).

    Invalid geometry raises `ValueError` naming the field and its valid range. Use
    [`bearingjax.BallBearing.from_mm`][] to build from millimetres.
    """

    n_balls: int = eqx.field(static=True, converter=_as_count)
    ball_diameter: float | Scalar = real_field()
    pitch_diameter: float | Scalar = real_field()
    inner_groove_radius: float | Scalar = real_field()
    outer_groove_radius: float | Scalar = real_field()
    diametral_clearance: float | Scalar = real_field()
    material: Material = eqx.field(default_factory=Material)
    race_control: str = eqx.field(static=True, default="outer")

    def __check_init__(self):
        check_race_control(self.race_control)
        if not isinstance(self.n_balls, int) or isinstance(self.n_balls, bool) or self.n_balls < 3:
            raise ValueError(f"n_balls = {self.n_balls!r} must be an integer >= 3")
        require("ball_diameter (m)", self.ball_diameter, 0.0)
        require("pitch_diameter (m)", self.pitch_diameter, 0.0)
        d = concrete(self.ball_diameter)
        dm = concrete(self.pitch_diameter)
        if d is not None and dm is not None:
            limit = dm * math.sin(math.pi / self.n_balls)
            require(
                "ball_diameter (m)",
                d,
                0.0,
                limit,
                hint=f": {self.n_balls} balls of this size do not fit around a pitch circle "
                f"of {dm:.6g} m (need D < d_m sin(pi/Z))",
            )
        if d is not None:
            require("inner_groove_radius (m)", self.inner_groove_radius, d / 2, hint=" (> D/2)")
            require("outer_groove_radius (m)", self.outer_groove_radius, d / 2, hint=" (> D/2)")
        ri, ro, pd = (
            concrete(self.inner_groove_radius),
            concrete(self.outer_groove_radius),
            concrete(self.diametral_clearance),
        )
        if None not in (d, ri, ro):
            a = ri + ro - d
            require(
                "diametral_clearance (m)",
                pd,
                0.0,
                2 * a,
                low_open=False,
                hint=" (0 <= P_d < 2(r_i + r_o - D); larger clearance leaves no contact angle)",
            )

    @classmethod
    def from_mm(
        cls,
        n_balls: int,
        ball_diameter: float,
        pitch_diameter: float,
        inner_groove_radius: float,
        outer_groove_radius: float,
        diametral_clearance: float,
        material: Material | None = None,
        race_control: str = "outer",
    ) -> "BallBearing":
        """Build a bearing from dimensions in millimetres (see the class for the fields)."""
        return cls(
            n_balls=n_balls,
            ball_diameter=ball_diameter * 1e-3,
            pitch_diameter=pitch_diameter * 1e-3,
            inner_groove_radius=inner_groove_radius * 1e-3,
            outer_groove_radius=outer_groove_radius * 1e-3,
            diametral_clearance=diametral_clearance * 1e-3,
            material=Material() if material is None else material,
            race_control=race_control,
        )

    # ---- derived geometry -------------------------------------------------------------
    @property
    def curvature_centre_distance(self) -> Scalar:
        """`A = r_i + r_o - D` (m), distance of the groove centres at zero load."""
        return self.inner_groove_radius + self.outer_groove_radius - self.ball_diameter

    @property
    def free_contact_angle(self) -> Scalar:
        """`alpha_0 = arccos(1 - P_d / (2A))` (rad)."""
        return jnp.arccos(1.0 - self.diametral_clearance / (2.0 * self.curvature_centre_distance))

    @property
    def inner_ball_offset(self) -> Scalar:
        """`l_i = r_i - D/2` (m), ball centre to inner groove centre at zero load (Eq 9)."""
        return self.inner_groove_radius - 0.5 * self.ball_diameter

    @property
    def outer_ball_offset(self) -> Scalar:
        """`l_o = r_o - D/2` (m), ball centre to outer groove centre at zero load (Eq 9)."""
        return self.outer_groove_radius - 0.5 * self.ball_diameter

    @property
    def inner_groove_centre_radius(self) -> Scalar:
        """`R_i = d_m'/2 + l_i cos(alpha_0)` (m), Eq 7."""
        return 0.5 * self.pitch_diameter + self.inner_ball_offset * jnp.cos(self.free_contact_angle)

    @property
    def outer_groove_centre_radius(self) -> Scalar:
        """`R_o = d_m'/2 - l_o cos(alpha_0)` (m), Eq 8."""
        return 0.5 * self.pitch_diameter - self.outer_ball_offset * jnp.cos(self.free_contact_angle)

    @property
    def ball_mass(self) -> Scalar:
        """`m_b = rho pi D^3 / 6` (kg)."""
        return self.material.density * jnp.pi * self.ball_diameter**3 / 6.0

    @property
    def ball_polar_inertia(self) -> Scalar:
        """`I_p = m_b D^2 / 10` (kg m^2), solid sphere."""
        return self.ball_mass * self.ball_diameter**2 / 10.0

    @property
    def inner_hertz_constant(self) -> Scalar:
        """`K_i` (N/m^1.5) of Eq 13, exact Hertz theory at the free contact angle."""
        rho = race_curvatures(
            self.ball_diameter,
            self.inner_groove_radius,
            self.pitch_diameter,
            self.free_contact_angle,
            "inner",
        )
        return hertz_constant(*rho, self.material.contact_modulus)

    @property
    def outer_hertz_constant(self) -> Scalar:
        """`K_o` (N/m^1.5) of Eq 13, exact Hertz theory at the free contact angle."""
        rho = race_curvatures(
            self.ball_diameter,
            self.outer_groove_radius,
            self.pitch_diameter,
            self.free_contact_angle,
            "outer",
        )
        return hertz_constant(*rho, self.material.contact_modulus)
