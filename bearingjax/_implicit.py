"""One implicit-root helper: a safeguarded scalar Newton solve whose derivatives of every order
come from the implicit function theorem.

The JVP rule calls the solve again (as `optimistix._ad.implicit_jvp` does), so when JAX
differentiates the rule for a second derivative it meets this rule again rather than the
iterations: `x(theta)` with `g(x(theta), theta) = 0` gets
`dx = -(g_theta . dtheta) / g_x` at every order. The older idiom, one live Newton step on a
stop-gradient root, has the right first derivative but drops the terms of `d(g_x)` and gives
wrong second derivatives.

The iteration is Newton's method safeguarded by bisection on a bracket `[lo, hi]` that is
first expanded upward until the residual changes sign (`rtsafe` of Numerical Recipes): it
converges for any continuous monotone residual, including those that are flat where a contact
opens (where plain Newton stalls on a zero slope).
"""

import equinox as eqx
import jax
import jax.numpy as jnp

_EXPAND_STEPS = 60  # hi *= expand, at most this often, until the residual changes sign


def _value_and_slope(fn, x, args):
    return jax.jvp(lambda x_: fn(x_, args), (x,), (jnp.ones_like(x),))


def _safeguarded_newton(fn, args, x0, lo, hi, steps, expand, xtol):
    f_lo = fn(lo, args)

    def grow(carry):
        i, hi_, f_hi = carry
        hi_ = hi_ * expand
        return i + 1, hi_, fn(hi_, args)

    def keep_growing(carry):
        i, _, f_hi = carry
        return (i < _EXPAND_STEPS) & (jnp.sign(f_hi) == jnp.sign(f_lo)) & jnp.isfinite(f_hi)

    _, hi, f_hi = jax.lax.while_loop(keep_growing, grow, (0, hi, fn(hi, args)))
    # Orient the bracket so that f(a) < 0 < f(b).
    flip = f_lo > 0
    a, b = jnp.where(flip, hi, lo), jnp.where(flip, lo, hi)
    x = jnp.clip(x0, jnp.minimum(lo, hi), jnp.maximum(lo, hi))

    def step(carry):
        i, x, a, b, dx_old, _ = carry
        f, df = _value_and_slope(fn, x, args)
        a = jnp.where(f < 0, x, a)
        b = jnp.where(f > 0, x, b)
        newton = x - f / jnp.where(df == 0, 1.0, df)
        lo_, hi_ = jnp.minimum(a, b), jnp.maximum(a, b)
        ok = (df != 0) & (newton > lo_) & (newton < hi_) & jnp.isfinite(newton)
        x_new = jnp.where(ok, newton, 0.5 * (a + b))
        x_new = jnp.where(f == 0, x, x_new)
        return i + 1, x_new, a, b, jnp.abs(x_new - x), jnp.abs(x_new - x) > xtol * jnp.abs(x_new)

    def cont(carry):
        i, *_, moving = carry
        return (i < steps) & moving

    init = (0, x, a, b, jnp.inf * jnp.ones_like(x), jnp.ones((), bool))
    _, x, *_ = jax.lax.while_loop(cont, step, init)
    return x


@eqx.filter_custom_jvp
def _root(args, x0, lo, hi, *, fn, steps, expand, xtol):
    sg = jax.lax.stop_gradient
    return _safeguarded_newton(
        fn, jax.tree_util.tree_map(sg, args), sg(x0), sg(lo), sg(hi), steps, expand, xtol
    )


@_root.def_jvp
def _root_jvp(primals, tangents, *, fn, steps, expand, xtol):
    args, x0, lo, hi = primals
    t_args = tangents[0]
    x = _root(args, x0, lo, hi, fn=fn, steps=steps, expand=expand, xtol=xtol)
    g_x = jax.jvp(lambda x_: fn(x_, args), (x,), (jnp.ones_like(x),))[1]
    _, g_t = eqx.filter_jvp(lambda a: fn(x, a), (args,), (t_args,))
    return x, -g_t / g_x


def scalar_root(fn, args, x0, lo, hi, *, steps: int = 60, expand: float = 2.0, xtol: float = 1e-15):
    """Root `x` of `fn(x, args) = 0`, differentiable to every order in `args`.

    **Arguments:**

    - `fn`: a module-level function `(x, args) -> residual` (scalars), continuous and
      monotone on the bracket; it must not close over arrays (pass them in `args`).
    - `args`: a pytree of arrays; derivatives flow to its floating leaves.
    - `x0`: starting point (clipped into the bracket).
    - `lo`, `hi`: bracket; `hi` is multiplied by `expand` until `fn` changes sign (so `hi`
      may be an underestimate when `lo < hi` and `hi > 0`).
    - `steps`: most Newton/bisection iterations; `xtol`: relative step that ends them.

    **Returns:** `x` (scalar). Check the residual `fn(x, args)` to judge convergence: a
    residual that never changes sign on the expanded bracket leaves `x` at an end of it.
    """
    x0, lo, hi = (jnp.asarray(v, float) for v in (x0, lo, hi))
    return _root(args, x0, lo, hi, fn=fn, steps=steps, expand=expand, xtol=xtol)
