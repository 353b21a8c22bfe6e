"""One way to fail: result codes carried by every result object, and the `throw=` policy.

[`bearingjax.RESULTS`][] extends Diffrax's enumeration (which extends optimistix's and lineax's), so
every code a Diffrax solve can return is one of ours too (`RESULTS.promote(sol.result)`), and
bearingjax adds the reasons its own solves fail for. Every result object carries a `result`
field (an element of [`bearingjax.RESULTS`][], batched under `vmap`: one code per sample).

Every entry point takes `throw`:

- `throw=True` (default): a failure raises [`bearingjax.SolverError`][] with the reason, outside
  `jit`; under an outer `jit`/`vmap` it raises at run time through `eqx.error_if`.
- `throw=False`: the result comes back with its code (and the values it had), never a
  silent NaN in a field that claims success. Read `result.result` (or `.success`).
"""

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np


class RESULTS(diffrax.RESULTS):  # pyright: ignore[reportGeneralTypeIssues]
    """Result codes of bearingjax (Diffrax's, optimistix's and lineax's included)."""

    ball_equilibrium_not_converged = (
        "A ball's contact equilibrium (Eqs 11-20) did not converge to tolerance."
    )
    contact_lost = (
        "A ball lost contact with a race (an unloaded ball): the preload is too small for the "
        "speed, the load or the waviness; increase the preload or reduce the waviness or "
        "speed, or, where balls do unload (a radial load beyond the preload), let them: "
        "Spindle(contact_loss='allow')."
    )
    preload_not_carried = (
        "The axial preload cannot be carried by the bearing at this speed (no axial offset "
        "balances it with both contacts of every ball loaded)."
    )
    preload_not_converged = "The scalar preload solve did not converge to tolerance."
    race_control_not_carried = (
        "Under inner-race control the friction that balances the balls' gyroscopic moment "
        "(2 M_G / D at the inner contact) would carry more than the axial preload, so the inner "
        "contact unloads: the hypothesis does not hold at this speed and preload (see "
        "OperatingPoint.traction and .jones_ratio); use race_control='outer' or more preload."
    )
    nonfinite_value = "A non-finite value (NaN or inf) appeared in the result."
    identification_not_converged = (
        "The identification's optimiser stopped before meeting its convergence criterion."
    )
    posterior_not_converged = (
        "The NUTS chains of the posterior did not mix (an R-hat over 1.05, an effective sample "
        "size under 100, or divergent transitions)."
    )
    series_not_converged = (
        "The spectral engine's series in the waviness does not converge here (its equation "
        "residual exceeds series_rtol): the waviness is too large for the contact deflection; "
        "use simulate (or method='time')."
    )
    linearisation_not_time_invariant = (
        "The linearised bearings depend on the cage angle (balls not all alike, e.g. a radial "
        "load or displacement): the first-order frequency-domain path does not apply; use simulate."
    )


class SolverError(RuntimeError):
    """A solve failed; `result` is the [`bearingjax.RESULTS`][] code and the message gives the
    reason."""

    def __init__(self, message: str, result=None):
        super().__init__(message)
        self.result = result


def is_successful(result) -> jax.Array:
    """Boolean array: True where `result` is `RESULTS.successful` (elementwise under vmap)."""
    return result == RESULTS.successful


def code_names(result) -> np.ndarray:
    """The codes' names (e.g. `"contact_lost"`) as a numpy string array of the batch shape."""
    names = {int(item._value): name for name, item in RESULTS._name_to_item.items()}
    values = np.asarray(result._value)
    return np.vectorize(lambda v: names[int(v)], otypes=[object])(values).astype(str)


def code_counts(result) -> dict:
    """`{name: count}` over a (batched) result, failures and successes alike."""
    names, counts = np.unique(code_names(result).ravel(), return_counts=True)
    return {str(n): int(c) for n, c in zip(names, counts)}


def message(result) -> str:
    """Message of the first failure in a concrete (possibly batched) result; "" if none."""
    values = np.asarray(result._value).ravel()
    ok = int(RESULTS.successful._value)
    bad = values[values != ok]
    if bad.size == 0:
        return ""
    return RESULTS._index_to_message[int(bad[0])]


def raise_if_failed(result, what: str, token=None, detail: str = ""):
    """Apply `throw=True`: raise [`bearingjax.SolverError`][] naming `what` and the reason.

    Concrete `result` (outside `jit`): raises at once. Traced `result`: returns `token` with
    an `eqx.error_if` attached, so that the error is raised at run time. Batched results
    raise if any member failed, with the count.
    """
    if result.is_traced():
        if token is None:
            raise ValueError("raise_if_failed: a traced result needs a token to attach to")
        return result.error_if(token, jnp.any(~is_successful(result)))
    values = np.asarray(result._value)
    n_bad = int(np.sum(values != int(RESULTS.successful._value)))
    if n_bad:
        count = f" ({n_bad} of {values.size} samples)" if values.size > 1 else ""
        extra = f" {detail}" if detail else ""
        raise SolverError(f"{what}: {message(result)}{count}{extra}", result)
    return token


def first_failure(*checks) -> "RESULTS":
    """Combine `(failed, code)` pairs in order of priority: the first that fails wins.

    Each `failed` is a boolean array (broadcastable across the pairs); returns a result of the
    broadcast shape that is `successful` where none failed.
    """
    value = jnp.asarray(RESULTS.successful._value)
    for failed, code in reversed(checks):
        value = jnp.where(failed, code._value, value)
    return _item(value)


def _item(value) -> "RESULTS":
    """A (possibly batched) [`bearingjax.RESULTS`][] element from its integer value(s)."""
    return eqx.tree_at(lambda r: r._value, RESULTS.successful, value)


def where_failed(result, value, fill):
    """`value` where `result` is successful, else `fill` (for masking per-sample summaries)."""
    ok = is_successful(result)
    return jax.tree_util.tree_map(
        lambda v: jnp.where(
            jnp.reshape(ok, jnp.shape(ok) + (1,) * (jnp.ndim(v) - jnp.ndim(ok))), v, fill
        ),
        value,
    )


__all__ = [
    "RESULTS",
    "SolverError",
    "code_counts",
    "code_names",
    "eqx",
    "first_failure",
    "is_successful",
    "message",
    "raise_if_failed",
    "where_failed",
]
