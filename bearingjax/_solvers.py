"""Time integrators. Diffrax's Tsit5, Dopri5 and Dopri8, and the paper's Runge-Kutta-Fehlberg
4(5) built from its Butcher tableau (Fehlberg 1969, Table III)."""

from collections.abc import Callable
from typing import ClassVar

import diffrax
import jax
import numpy as np

# Fehlberg's 4(5) pair. The paper integrates with "the Runge-Kutta-Fehlberg method": the
# classical scheme propagates the 4th-order solution and uses the 5th-order one for the error.
_B4 = np.array([25 / 216, 0.0, 1408 / 2565, 2197 / 4104, -1 / 5, 0.0])
_B5 = np.array([16 / 135, 0.0, 6656 / 12825, 28561 / 56430, -9 / 50, 2 / 55])
_RKF45_TABLEAU = diffrax.ButcherTableau(
    c=np.array([1 / 4, 3 / 8, 12 / 13, 1.0, 1 / 2]),
    b_sol=_B4,
    b_error=_B4 - _B5,
    a_lower=(
        np.array([1 / 4]),
        np.array([3 / 32, 9 / 32]),
        np.array([1932 / 2197, -7200 / 2197, 7296 / 2197]),
        np.array([439 / 216, -8.0, 3680 / 513, -845 / 4104]),
        np.array([-8 / 27, 2.0, -3544 / 2565, 1859 / 4104, -11 / 40]),
    ),
)


def _hermite(t0, t1, y0, y1, k):
    # Cubic Hermite dense output. `from_k` would take the last stage as the end derivative, but
    # Fehlberg's last stage sits at c = 1/2; the stage at c = 1 (index 4) is the right one
    # (error 2e-6 instead of 5e-4 on y'' = -y at rtol 1e-8, benchmark_simulate.py).
    return diffrax.ThirdOrderHermitePolynomialInterpolation(
        t0=t0,
        t1=t1,
        y0=y0,
        y1=y1,
        k0=jax.tree_util.tree_map(lambda x: x[0], k),
        k1=jax.tree_util.tree_map(lambda x: x[4], k),
    )


class RKF45(diffrax.AbstractERK):
    """Runge-Kutta-Fehlberg 4(5), the integrator of the paper: 6 stages, 4th-order solution,
    embedded 5th-order error estimate, cubic Hermite dense output."""

    tableau: ClassVar[diffrax.ButcherTableau] = _RKF45_TABLEAU
    interpolation_cls: ClassVar[Callable[..., diffrax.AbstractLocalInterpolation]] = staticmethod(
        lambda *, t0, t1, y0, y1, k: _hermite(t0, t1, y0, y1, k)
    )

    def order(self, terms):
        del terms
        return 4


SOLVERS = {
    "tsit5": diffrax.Tsit5,
    "dopri5": diffrax.Dopri5,
    "dopri8": diffrax.Dopri8,
    "rkf45": RKF45,
}


def get_solver(name_or_solver):
    """A Diffrax solver from a name (`"tsit5"`, `"dopri5"`, `"dopri8"`, `"rkf45"`), or
    a Diffrax solver as it is."""
    if isinstance(name_or_solver, str):
        try:
            return SOLVERS[name_or_solver.lower()]()
        except KeyError:
            raise ValueError(
                f"solver must be one of {sorted(SOLVERS)} or a diffrax solver, "
                f"got {name_or_solver!r}"
            ) from None
    return name_or_solver
