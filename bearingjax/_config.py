"""Precision policy: bearingjax computes in float64.

Ball deflections are ~1e-5 of the bearing dimensions and contact forces enter through
`delta ** 1.5`; float32 loses the waviness signal entirely. We therefore switch JAX to
64-bit on import (`jax_enable_x64`). This is a process-wide JAX setting: it is the
choice diffrax's and jax-md's test suites make, and a library of this kind is useless in
float32. If a user has explicitly disabled x64 *after* importing bearingjax, the public
entry points raise [`bearingjax.PrecisionError`][] with the fix.
"""

import os

# XLA:CPU scheduling, set before JAX starts its CPU backend (XLA reads XLA_FLAGS once). The
# time solve is ~140 tiny kernels per right-hand side (32-element arrays); XLA's default
# "concurrency-optimised" schedule hands independent kernels to a thread pool, and on such
# kernels the hand-offs cost more than they gain: measured on a 2-core CPU, paper case 1, one
# simulated second took 4.0-5.0 s with the default and 2.9-3.0 s with this flag (the same as
# pinning the process to one core), bitwise identical results. Opt out with
# BEARINGJAX_XLA_CPU_TUNING=0, or by setting the flag in XLA_FLAGS yourself.
XLA_CPU_FLAG = "--xla_cpu_enable_concurrency_optimized_scheduler=false"


def _tune_xla_cpu() -> str:
    """Add `XLA_CPU_FLAG` to `XLA_FLAGS` if allowed; returns what was done."""
    if os.environ.get("BEARINGJAX_XLA_CPU_TUNING", "1").strip().lower() in ("0", "false", "no"):
        return "off (BEARINGJAX_XLA_CPU_TUNING=0)"
    current = os.environ.get("XLA_FLAGS", "")
    if "xla_cpu_enable_concurrency_optimized_scheduler" in current:
        return "left to XLA_FLAGS (set by the user)"
    try:
        from jax._src import xla_bridge

        started = xla_bridge.backends_are_initialized()
    except Exception:  # noqa: BLE001  (a private API: if it moves, do not guess)
        started = True
    if started:
        return "not applied (JAX had already started its backends)"
    os.environ["XLA_FLAGS"] = f"{current} {XLA_CPU_FLAG}".strip()
    return "applied"


XLA_CPU_TUNING = _tune_xla_cpu()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

jax.config.update("jax_enable_x64", True)


class PrecisionError(RuntimeError):
    """Raised when JAX is not computing in float64."""


def check_float64() -> None:
    """Raise [`bearingjax.PrecisionError`][] unless JAX computes in float64."""
    if jnp.zeros(()).dtype != jnp.float64:
        raise PrecisionError(
            "bearingjax needs float64: call jax.config.update('jax_enable_x64', True) "
            "before using it (bearingjax enables it on import; something disabled it)."
        )
