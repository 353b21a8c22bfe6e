"""Hertz point contact: complete elliptic integrals and load-deflection constants.

The load-deflection law of a ball on a raceway is `Q = K delta**1.5` (paper Eq 13). `K`
follows from classical Hertz theory (Harris & Kotzalas, *Rolling Bearing Analysis*, ch. 6):

- curvature sum `sum_rho` and difference `F(rho)` of the two bodies,
- the ellipticity `kappa = a/b` solves
  `F(rho) = ((kappa^2+1) E(e) - 2 K(e)) / ((kappa^2-1) E(e))`
  with `e^2 = 1 - 1/kappa^2` (exact, no curve fit),
- `delta* = (2 K(e)/pi) (pi / (2 kappa^2 E(e)))^(1/3)` and
  `K = (E'/3) (2/delta*)^(3/2) / sqrt(sum_rho)` with `E' = E/(1-nu^2)` for two bodies of one
  material.

Everything is JAX and differentiable. The elliptic integrals use the arithmetic-geometric mean
(quadratic convergence, a fixed 8 steps reach float64 round-off for `m < 0.9999`); the
ellipticity is a safeguarded Newton solve differentiated to every order by the implicit
function theorem (`bearingjax._implicit`).
"""

import jax
import jax.numpy as jnp

from ._custom_types import Scalar, ScalarLike
from ._implicit import scalar_root

_AGM_STEPS = 8
_KAPPA_NEWTON_STEPS = 40


def ellipk_ellipe(m: ScalarLike) -> tuple[Scalar, Scalar]:
    """Complete elliptic integrals of the first and second kind, `K(m)` and `E(m)`.

    **Arguments:**

    - `m`: the parameter `m = e^2` (modulus squared), `0 <= m < 1`.

    **Returns:** `(K(m), E(m))` by the arithmetic-geometric mean
    (`E = K (1 - sum_n 2^(n-1) c_n^2)`).
    """
    m = jnp.asarray(m, dtype=float)

    def step(_, carry):
        a, b, s, power = carry
        c = 0.5 * (a - b)
        return 0.5 * (a + b), jnp.sqrt(a * b), s + power * c * c, 2.0 * power

    init = (jnp.ones_like(m), jnp.sqrt(1.0 - m), 0.5 * m, jnp.ones_like(m))  # s_0 = c_0^2 / 2
    a, _, s, _ = jax.lax.fori_loop(0, _AGM_STEPS, step, init)
    k = jnp.pi / (2.0 * a)
    return k, k * (1.0 - s)


def _curvature_difference_of_kappa(kappa: Scalar) -> Scalar:
    m = 1.0 - 1.0 / kappa**2
    k, e = ellipk_ellipe(m)
    return ((kappa**2 + 1.0) * e - 2.0 * k) / ((kappa**2 - 1.0) * e)


def _ellipticity_residual(u, f):
    return _curvature_difference_of_kappa(jnp.exp(u)) - f


def ellipticity(curvature_difference: ScalarLike) -> Scalar:
    """Hertz ellipticity `kappa = a/b` of the contact ellipse for a given `F(rho)`.

    **Arguments:**

    - `curvature_difference`: `F(rho)` in `(0, 1)`.

    **Returns:** `kappa > 1`, exact to round-off: safeguarded Newton on `u = log kappa`
    from the Hamrock-Brewe estimate, differentiated to every order by the implicit function
    theorem (`bearingjax._implicit.scalar_root`).
    """
    f = jnp.asarray(curvature_difference, dtype=float)
    # Hamrock-Brewe: kappa ~ 1.0339 (Ry/Rx)^0.636 with Ry/Rx = (1+F)/(1-F).
    u0 = jnp.log(1.0339) + 0.636 * jnp.log((1.0 + f) / (1.0 - f))
    # F(kappa) rises from 0 at kappa = 1 towards 1; the bracket [1e-9, 2 u0] is expanded
    # upward by the solver if needed.
    u = scalar_root(
        _ellipticity_residual, f, u0, 1e-9, jnp.maximum(2.0 * u0, 1e-3), steps=_KAPPA_NEWTON_STEPS
    )
    return jnp.exp(u)


def hertz_constant(
    rho_1: ScalarLike, rho_2: ScalarLike, rho_3: ScalarLike, rho_4: ScalarLike, e_prime: ScalarLike
) -> Scalar:
    """Load-deflection constant `K` of a Hertz point contact, `Q = K delta^1.5` (Eq 13).

    **Arguments:**

    - `rho_1`, `rho_2`: curvatures (1/m) of body I in the planes 1 and 2 (a ball: `2/D`, `2/D`).
    - `rho_3`, `rho_4`: curvatures of body II in the same planes (concave negative).
    - `e_prime`: contact modulus `E'` (Pa), `2/E' = (1-nu_I^2)/E_I + (1-nu_II^2)/E_II`.

    **Returns:** `K` in N/m^1.5.
    """
    sum_rho = rho_1 + rho_2 + rho_3 + rho_4
    f_rho = ((rho_1 - rho_2) + (rho_3 - rho_4)) / sum_rho
    f_rho = jnp.abs(f_rho)
    kappa = ellipticity(f_rho)
    k, e = ellipk_ellipe(1.0 - 1.0 / kappa**2)
    delta_star = (2.0 * k / jnp.pi) * (jnp.pi / (2.0 * kappa**2 * e)) ** (1.0 / 3.0)
    return (e_prime / 3.0) * (2.0 / delta_star) ** 1.5 / jnp.sqrt(sum_rho)


def contact_ellipse_factor(
    rho_1: ScalarLike, rho_2: ScalarLike, rho_3: ScalarLike, rho_4: ScalarLike
) -> tuple[Scalar, Scalar]:
    """`(a*, E(e))` of a Hertz point contact: the dimensionless semi-major axis
    `a* = (2 kappa^2 E(e) / pi)^(1/3)`, so that `a = a* (3 Q / (sum_rho E'))^(1/3)` for two
    bodies of one material (Harris & Kotzalas, Eq 6.38), and the complete elliptic integral
    of the second kind of the contact ellipse. Curvatures as in `hertz_constant`."""
    sum_rho = rho_1 + rho_2 + rho_3 + rho_4
    f_rho = jnp.abs(((rho_1 - rho_2) + (rho_3 - rho_4)) / sum_rho)
    kappa = ellipticity(f_rho)
    _, e = ellipk_ellipe(1.0 - 1.0 / kappa**2)
    return (2.0 * kappa**2 * e / jnp.pi) ** (1.0 / 3.0), e


def race_curvatures(
    ball_diameter: ScalarLike,
    groove_radius: ScalarLike,
    pitch_diameter: ScalarLike,
    contact_angle: ScalarLike,
    race: str,
) -> tuple[Scalar, Scalar, Scalar, Scalar]:
    """Curvatures (1/m) of a ball and an inner or outer raceway at their contact.

    `gamma = D cos(alpha)/d_m`; inner race `(2/D) gamma/(1-gamma)` and `-1/r_i`; outer race
    `-(2/D) gamma/(1+gamma)` and `-1/r_o` (Harris & Kotzalas, Eqs 2.27-2.30).
    """
    d = ball_diameter
    gamma = d * jnp.cos(contact_angle) / pitch_diameter
    if race == "inner":
        rho_circ = (2.0 / d) * gamma / (1.0 - gamma)
    elif race == "outer":
        rho_circ = -(2.0 / d) * gamma / (1.0 + gamma)
    else:
        raise ValueError(f"race must be 'inner' or 'outer', got {race!r}")
    return 2.0 / d, 2.0 / d, rho_circ, -1.0 / groove_radius
