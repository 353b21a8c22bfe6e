"""The rotor's static equilibrium under the spindle's point loads (`RotorModel.static_q`),
with the time solve's own ball solve: where `simulate` starts, and what `natural_frequencies`
and `spindle_operating_point(q="static")` of a loaded spindle are about."""

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._dynamics import _loads_and_contacts, _scales, bearing_loads_at
from ._loads import constant_load
from ._model import RotorModel
from ._results import RESULTS, first_failure


@eqx.filter_jit
def static_equilibrium(model: RotorModel) -> RotorModel:
    """`model` with `static_q`, the rotor's static displacement under its spindle's point loads
    (`RotorModel.static_q`), and the code of that solve in `result`.

    Newton's method (optimistix, implicit adjoint: derivatives with respect to the loads, the
    preload, the bearings by the implicit function theorem) on the rotor's five force and
    moment balances, with the time solve's own ball solve and ball azimuths at `t = 0` (ball 1
    of every bearing at azimuth 0). A radial load makes the stiffness vary with the cage angle,
    so the equilibrium does too (by the varying compliance, at `Z f_c`); this is the one at
    `t = 0`, where `simulate` starts. The preload offsets stay as solved without the loads (a
    rigid preload: an axial load moves the rotor between the bearings). Codes: `contact_lost`
    where a ball unloads at the equilibrium (the load is too large for the preload; not with
    `Spindle.contact_loss="allow"`, where the unloaded balls carry nothing),
    `ball_equilibrium_not_converged`, or optimistix's code where Newton did not converge.
    """
    sp = model.spindle
    sq, _ = _scales()
    f0 = constant_load(sp)
    preload = jnp.asarray(sp.preload, float)
    fscale = jnp.maximum(jnp.max(jnp.abs(f0)), preload)

    def residual(y, args):
        m, share = args
        ld, ok = bearing_loads_at(m, 0.0, y * sq, None)
        return jnp.where(ok, (ld.sum(axis=0) + share * f0) / fscale, jnp.nan)

    def newton(y0, share):
        return optx.root_find(
            residual,
            optx.Newton(rtol=1e-11, atol=1e-11),
            y0,
            args=(model, share),
            max_steps=64,
            throw=False,
        )

    guess = jnp.linalg.solve(model.stiffness, f0) / sq  # q = K^-1 f, first order
    sol = newton(guess, jnp.ones(()))

    def continued(_):
        # A load many times the preload: Hertz stiffening puts the first-order guess far
        # beyond the equilibrium (there the ball solves fail). Continuation in the load
        # instead, from the share the preload's stiffness describes, times 4 a stage (each
        # Newton starts from the last stage's equilibrium), then the full load from there.
        load = jnp.maximum(jnp.max(jnp.abs(f0)), 1e-300)
        share0 = jnp.minimum(1.0, preload / load)

        def stage(carry):
            y, share, _ = carry
            s = newton(y, share)
            ok = s.result == optx.RESULTS.successful
            nxt = jnp.minimum(1.0, 4.0 * share)
            return jnp.where(ok, s.value, y), nxt, ~ok

        def more(carry):
            _, share, failed = carry
            return (share < 1.0) & ~failed

        y, _, _ = jax.lax.while_loop(more, stage, (share0 * guess, share0, jnp.zeros((), bool)))
        return newton(jax.lax.stop_gradient(y), jnp.ones(()))

    sol = jax.lax.cond(sol.result == optx.RESULTS.successful, lambda _: sol, continued, None)
    q = sol.value * sq
    _, ok, contact = _loads_and_contacts(model, 0.0, q, None)
    # Where Newton fails, a ball unloaded at the first-order displacement tells why.
    _, _, contact_lin = _loads_and_contacts(model, 0.0, guess * sq, None)
    failed = sol.result != optx.RESULTS.successful
    refuse = sp.contact_loss == "refuse"
    result = first_failure(
        (model.result != RESULTS.successful, model.result),
        (failed & ~(jnp.min(contact_lin) > 0.0) & refuse, RESULTS.contact_lost),
        # A Newton stopped by a ball solve that failed (its residual NaN) says so.
        (failed & ~ok, RESULTS.ball_equilibrium_not_converged),
        (failed, RESULTS.promote(sol.result)),
        (~ok, RESULTS.ball_equilibrium_not_converged),
        (~(jnp.min(contact) > 0.0) & refuse, RESULTS.contact_lost),
        (~jnp.all(jnp.isfinite(q)), RESULTS.nonfinite_value),
    )
    return eqx.tree_at(
        lambda m: (m.static_q, m.result), model, (q, result), is_leaf=lambda x: x is None
    )
