"""Pathwise sensitivities of Monte Carlo levels to the parameters of the waviness distribution:
which order's tolerance to tighten."""

import equinox as eqx
import jax
import jax.numpy as jnp

from .distributions import WavinessDistribution, flat_parameters, parameter_names, sample_key
from .linear import split_linear
from .summary import SummarySpec, sample_summary, study_setup


def mean_level(model, distribution, spec: SummarySpec, column: str, keys, limit=None, width=None):
    """Mean of summary `column` over the samples of `keys` (or, with `limit` and `width`, the
    smoothed exceedance probability `mean(sigmoid((level - limit) / width))`); the function
    whose gradient [`bearingjax.sensitivity`][] takes. Differentiable in `distribution`."""
    vals = jax.vmap(lambda k: sample_summary(model, distribution, spec, k)[column])(keys)
    if limit is not None:
        vals = jax.nn.sigmoid((vals - limit) / width)
    return jnp.mean(vals)


@eqx.filter_jit
def _value_and_grad(model, distribution, spec, column, keys, limit, width):
    f = lambda d: mean_level(model, d, spec, column, keys, limit, width)  # noqa: E731
    return eqx.filter_value_and_grad(f)(distribution)


def sensitivity(
    model,
    distribution,
    column: str,
    n_samples: int,
    seed: int = 0,
    *,
    duration=None,
    transient=None,
    sample_rate=20_000.0,
    bands=None,
    window="hann",
    limit=None,
    width=None,
    simulate_options=None,
    method: str = "time",
    levels: str = "steady",
):
    """Pathwise derivative of the mean of `column` (or of the smoothed exceedance probability
    of `limit`, with sigmoid `width`) with respect to every parameter of `distribution`, at
    fixed keys `sample_key(seed, i)`, through the vmapped simulation and the implicit ball
    equilibria.

    **Returns:** `(value, gradient, table)`: the value, the gradient (a distribution-shaped
    pytree) and a list of `(parameter name, derivative, derivative x parameter)` rows sorted
    by `|derivative x parameter|` (the effect of a 100 % change of a tolerance, to first
    order): the order whose tolerance to tighten comes first.

    `method`, `levels`, `duration`, `transient`: as [`bearingjax.monte_carlo`][] (the
    derivative of the steady-state levels by default).
    """
    model, lin = split_linear(model, method)

    if isinstance(distribution, WavinessDistribution):
        distribution = (distribution,) + (None,) * (len(model.spindle.bearings) - 1)
    distribution = tuple(distribution)
    model, spec = study_setup(
        model,
        lin,
        distribution,
        method,
        levels,
        duration,
        transient,
        sample_rate,
        bands,
        window,
        simulate_options,
    )
    keys = jax.vmap(lambda i: sample_key(seed, i))(jnp.arange(n_samples, dtype=jnp.uint32))
    lim = None if limit is None else jnp.asarray(limit, float)
    wid = None if width is None else jnp.asarray(width, float)
    value, grad = _value_and_grad(model, distribution, spec, column, keys, lim, wid)
    g, p = flat_parameters(grad), flat_parameters(distribution)
    rows = sorted(zip(parameter_names(distribution), g, g * p), key=lambda r: -abs(r[2]))
    return float(value), grad, [(n, float(a), float(b)) for n, a, b in rows]


def plot_sensitivity(rows, ax=None, top: int = 15):
    """Bar plot of the sensitivity table (`derivative x parameter`), largest first."""
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r[2] != 0][:top]
    if ax is None:
        _, ax = plt.subplots(figsize=(6, 0.3 * len(rows) + 1))
    ax.barh([r[0] for r in rows][::-1], [r[2] for r in rows][::-1])
    ax.set_xlabel("d level / d log(parameter)")
    return ax
