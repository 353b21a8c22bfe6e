"""Precision policy: bearingjax computes in float64.

Ball deflections are ~1e-5 of the bearing dimensions and contact forces enter through
``delta ** 1.5``; float32 loses the waviness signal entirely. We therefore switch JAX to
64-bit on import (``jax_enable_x64``). This is a process-wide JAX setting: it is the
choice diffrax's and jax-md's test suites make, and a library of this kind is useless in
float32. If a user has explicitly disabled x64 *after* importing bearingjax, the public
entry points raise :class:`PrecisionError` with the fix.
"""

import jax
import jax.numpy as jnp

jax.config.update("jax_enable_x64", True)


class PrecisionError(RuntimeError):
    """Raised when JAX is not computing in float64."""


def check_float64() -> None:
    """Raise :class:`PrecisionError` unless JAX computes in float64."""
    if jnp.zeros(()).dtype != jnp.float64:
        raise PrecisionError(
            "bearingjax needs float64: call jax.config.update('jax_enable_x64', True) "
            "before using it (bearingjax enables it on import; something disabled it)."
        )
