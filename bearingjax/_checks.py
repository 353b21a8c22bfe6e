"""Argument checks and the small numerical helpers every module shares (one home for each).

Checks refuse bad input by name with the valid range, where the value is concrete; under
`jit`/`vmap`/`grad` traced values pass through unchecked (the solvers' result codes catch
what goes wrong there).
"""

import math

import jax
import jax.numpy as jnp
import numpy as np


def concrete(x):
    """Float value of a scalar `x` when it is concrete, else None (inside jit/vmap/grad, or an
    array with more than one element)."""
    try:
        return float(x)
    except (TypeError, jax.errors.ConcretizationTypeError, jax.errors.TracerArrayConversionError):
        return None
    except Exception:  # noqa: BLE001 - batched arrays under vmap
        return None


def concrete_array(x):
    """`x` as a float numpy array when it is concrete, else None (a tracer)."""
    try:
        return np.asarray(x, dtype=float)
    except Exception:  # noqa: BLE001 - tracers under jit/vmap/grad are not checked
        return None


def as_float_array(x):
    """Converter of array fields: a float JAX array."""
    return jnp.asarray(x, dtype=float)


def require_flag(name: str, value):
    """Refuse a static switch that is not a real bool (`"no"` would be truthy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")


def require(name: str, value, low=None, high=None, low_open=True, high_open=True, hint=""):
    """Refuse a value outside the range, non-finite, or not a number (where concrete)."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or value is None:
        raise ValueError(f"{name} must be a real number, got {value!r}")
    v = concrete(value)
    if v is None:
        return
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v!r} must be finite")
    bad = False
    if low is not None:
        bad |= v <= low if low_open else v < low
    if high is not None:
        bad |= v >= high if high_open else v > high
    if bad:
        lo = "-inf" if low is None else f"{low:.6g}"
        hi = "inf" if high is None else f"{high:.6g}"
        brackets = ("(" if low_open else "[") + f"{lo}, {hi}" + (")" if high_open else "]")
        raise ValueError(f"{name} = {v:.6g} is outside the valid range {brackets}{hint}")


def require_number(name: str, value):
    """Refuse a string, a bool or another non-number for a numeric argument."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or value is None:
        raise ValueError(f"{name} must be a real number, got {value!r}")
    if not isinstance(value, jax.Array):
        dt = np.asarray(value).dtype
        if dt.kind not in "iuf":
            raise ValueError(f"{name} must be a real number, got {value!r}")


def real(name, value, low=None, high=None, low_open=True, high_open=True):
    """A real scalar argument, checked: refuses strings, bools, NaN/inf and values outside the
    range. Python and numpy numbers come back as float; JAX arrays as they are (checked when
    concrete, passed through when traced)."""
    if isinstance(value, (str, bytes, bool, np.bool_)) or value is None:
        raise TypeError(f"{name} must be a real number, got {value!r}")
    if isinstance(value, (int, float, np.integer, np.floating)):
        v = float(value)
    else:
        try:
            arr = jnp.asarray(value)
        except (TypeError, ValueError):
            raise TypeError(f"{name} must be a real number, got {value!r}") from None
        if arr.shape != () or not jnp.issubdtype(arr.dtype, jnp.number):
            raise ValueError(f"{name} must be a real scalar, got {value!r}")
        v = concrete(arr)
        if v is None:
            return arr
        value = arr
    if not math.isfinite(v):
        raise ValueError(f"{name} = {v} must be finite")
    require(name, v, low, high, low_open, high_open)
    return v if isinstance(value, float | int | np.integer | np.floating) else value


def static_real(name, value, **kw):
    """`real` for arguments that fix shapes or solver settings: must be concrete."""
    v = real(name, value, **kw)
    if isinstance(v, jax.core.Tracer):
        raise TypeError(
            f"{name} must be a concrete number (it sets sizes/solver settings), "
            "not a traced value: pass it as a Python float"
        )
    return float(v)


def safe_sqrt(p):
    """`sqrt(p)` for `p > 0`, else 0, with a finite gradient everywhere (double `where`)."""
    pos = p > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, p, 1.0)), 0.0)
