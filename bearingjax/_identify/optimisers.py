"""The optimisers of the misfit, each over a batch of starts evaluated together (one compiled
program per evaluation, driven from Python so that every trial point reuses it):
Levenberg-Marquardt on the forward-mode residual Jacobian, optax L-BFGS directions with a
backtracking line search, optax Adam.

Each returns `(thetas, losses, history, iterations, evaluations, messages)`; a start whose
message begins with `"converged"` met its criterion. The first evaluation is checked before
any iteration (`check_start`): a start where the simulation fails everywhere, a model
whose line levels are wildly off the measured ones (wrong units), or a misfit that cannot move
(zero or non-finite derivatives) is refused with the likely cause.

Why not optimistix's `LevenbergMarquardt`: on the same residuals, from the same start (twin
experiment 1, 16 ms at 6 kHz, `experiments/benchmark_identify.py --optimistix`, 2-core CPU)
it took 10 steps against 3 iterations here, 22.8 s warm against 14.1 s (which includes the
standard errors' Jacobian) and 96.6 s against 66.9 s on the first call; and its whole loop is
one program, so the standard errors would need the Jacobian program compiled besides. optax's
L-BFGS is used for its directions; its zoom line search would put the simulation inside the
update (a second compiled program of the loss and gradient), not measured.
"""

import time

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import optax

from .._results import RESULTS, SolverError
from .misfit import jacobians, level_ratio, to_values, values_and_grads

OPTIMISERS = ("levenberg-marquardt", "lbfgs", "adam")
# Model over measured line levels beyond these at the start: units (N vs mN is exactly 1000x),
# not a wrong guess of the amplitudes (a start 2x off moves the lines about 2x; the limits
# leave 100x, so that a units error still shows when the start is also 10x off).
LEVEL_RATIO_LIMITS = (1e-2, 1e2)


def check_start(pb, vals, spectra, deriv):
    """Refuse a start the optimiser cannot use, with the likely cause.

    `vals`: losses of the starts; `spectra`: per channel, model spectra of the starts;
    `deriv`: gradients `(starts, p)` or Jacobians `(starts, m, p)`.
    """
    if not np.any(np.isfinite(vals)):
        raise SolverError(
            "identify: the simulation fails at every starting point (max_steps "
            "reached or a ball equilibrium failed); check the initial values",
            RESULTS.nonfinite_value,
        )
    d = np.asarray(deriv)[np.isfinite(vals)]
    d = d.reshape(d.shape[0], -1)
    if not np.all(np.isfinite(d)):
        raise ValueError(
            "identify: the misfit's derivative is NaN or inf at the start (the "
            "loss is finite): check the initial values"
        )
    if np.all(d == 0):
        raise ValueError(
            "identify: the misfit cannot move: its derivative with respect to "
            "every unknown is zero at the start (e.g. the phase of a component "
            "whose amplitude is zero, or lines far below the misfit's floor)"
        )
    s = int(np.argmax(np.isfinite(vals)))  # the first start that simulates
    ratio = level_ratio([np.asarray(x)[s] for x in spectra], pb)
    lo, hi = LEVEL_RATIO_LIMITS
    for name, r in zip(pb.names, ratio):
        if not lo <= r <= hi:
            raise ValueError(
                f"identify: in channel {name!r} the measured spectrum is "
                f"{1 / r if r > 0 else np.inf:.3g}x the "
                f"model's at the start (its strongest line in the bands): check units (N vs mN, "
                "m vs um) or the starting amplitudes (metres)"
            )


def _print(it, losses, thetas, unknowns, t_start, extra=""):
    best = int(np.argmin(losses))
    shown = ", ".join(f"{v:.5g}" for v in np.asarray(to_values(thetas[best], unknowns)))
    print(
        f"  identify: iteration {it:3d}  loss {losses[best]:.5e}  parameters [{shown}]  "
        f"{time.perf_counter() - t_start:6.1f} s{extra}",
        flush=True,
    )


def _start(vals, thetas, pb, progress, t_start):
    """The per-start bookkeeping of an optimiser: done flags, messages, loss history,
    iteration counts."""
    done = ~np.isfinite(vals)
    message = np.array(
        ["simulation failed at the start" if d else "most iterations reached" for d in done],
        dtype=object,
    )
    if progress:
        _print(0, vals, thetas, pb.unknowns, t_start)
    return done, message, [vals.copy()], np.zeros(len(vals), int)


def _converged(old, new, step, tolerance, xtol):
    """A small decrease (an increase, which only Adam accepts, does not count) or a tiny step."""
    return ((old >= new) & (old - new <= tolerance * np.abs(new))) | (
        np.max(np.abs(step), axis=-1) <= xtol
    )


def _vg(thetas, pb):
    vals, grads, (spectra, _) = values_and_grads(jnp.asarray(thetas), pb)
    return np.asarray(vals), np.asarray(grads), spectra


def lbfgs_or_adam(
    pb, thetas, *, optimiser, steps, learning_rate, tolerance, xtol, progress, t_start
):
    """optax L-BFGS (unit step, Armijo backtracking driven from Python, so that every trial
    point is a call of the one compiled loss-and-gradient program) or optax Adam."""
    if optimiser == "lbfgs":
        opt = optax.lbfgs(linesearch=None)
    else:
        opt = optax.adam(optax.exponential_decay(learning_rate, max(steps // 4, 1), 0.5))
    update = eqx.filter_jit(jax.vmap(opt.update))
    states = jax.vmap(opt.init)(jnp.asarray(thetas))
    vals, grads, spectra = _vg(thetas, pb)
    check_start(pb, vals, spectra, grads)
    done, message, history, iters = _start(vals, thetas, pb, progress, t_start)
    n = thetas.shape[0]
    evals = 1
    small = np.zeros(n, int)
    for it in range(1, steps + 1):
        upd, new_states = update(jnp.asarray(grads), states, jnp.asarray(thetas))
        upd = np.asarray(upd)
        slope = np.sum(upd * grads, axis=1)
        if optimiser == "lbfgs":
            # Not a descent direction (memory spoilt by noise): steepest descent, scaled to a
            # step of 0.1 in the largest unknown.
            bad = ~(slope < 0)
            if np.any(bad):
                g = grads[bad]
                upd[bad] = -0.1 * g / np.maximum(np.max(np.abs(g), axis=1, keepdims=True), 1e-300)
                slope[bad] = np.sum(upd[bad] * grads[bad], axis=1)
        alpha = np.ones(n)
        pending = ~done
        new_t, new_v, new_g = thetas.copy(), vals.copy(), grads.copy()
        for _ in range(12 if optimiser == "lbfgs" else 1):
            trial = np.where(pending[:, None], thetas + alpha[:, None] * upd, thetas)
            tv, tg, _ = _vg(trial, pb)
            evals += 1
            ok = (
                pending
                & np.isfinite(tv)
                & ((tv <= vals + 1e-4 * alpha * slope) | (optimiser == "adam"))
            )
            new_t[ok], new_v[ok], new_g[ok] = trial[ok], tv[ok], tg[ok]
            pending &= ~ok
            if not pending.any():
                break
            alpha = np.where(pending, 0.25 * alpha, alpha)
        if optimiser == "lbfgs":
            # Expansion: while the accepted point is still steep along the direction (the
            # curvature condition of Wolfe fails), try a longer step.
            grow = ~done & ~pending & (alpha == 1.0)
            for _ in range(3):
                grow &= np.sum(new_g * upd, axis=1) < 0.9 * slope
                if not grow.any():
                    break
                alpha = np.where(grow, 4.0 * alpha, alpha)
                trial = np.where(grow[:, None], thetas + alpha[:, None] * upd, thetas)
                tv, tg, _ = _vg(trial, pb)
                evals += 1
                ok = grow & np.isfinite(tv) & (tv < new_v) & (tv <= vals + 1e-4 * alpha * slope)
                new_t[ok], new_v[ok], new_g[ok] = trial[ok], tv[ok], tg[ok]
                grow &= ok
        moved = ~done & ~pending
        stuck = ~done & pending  # no decrease along the direction: at the noise floor
        small = np.where(
            moved & _converged(vals, new_v, new_t - thetas, tolerance, xtol), small + 1, 0
        )
        # Two small iterations in a row (one can be a short step along a poor direction).
        conv = moved & (small >= 2)
        keep = jnp.asarray(moved)
        states = jax.tree.map(
            lambda a, b: (
                jnp.where(keep.reshape((-1,) + (1,) * (a.ndim - 1)), a, b)
                if hasattr(a, "ndim") and a.ndim >= 1 and a.shape[0] == n
                else a
            ),
            new_states,
            states,
        )
        thetas, vals, grads = new_t, new_v, new_g
        iters[~done] = it
        message[conv] = "converged (loss or step below tolerance)"
        message[stuck] = "converged (the line search cannot lower the loss: noise floor)"
        done |= conv | stuck
        history.append(vals.copy())
        if progress:
            _print(it, vals, thetas, pb.unknowns, t_start)
        if done.all():
            break
    return thetas, vals, np.array(history), iters, evals, message


def _jac(thetas, pb):
    r, jac, spectra, loss, _ = jacobians(jnp.asarray(thetas), pb)
    return np.asarray(r), np.asarray(jac), np.asarray(loss), spectra


def levenberg_marquardt(pb, thetas, *, steps, tolerance, xtol, progress, t_start, **_):
    """Gauss-Newton with Marquardt's damping; each trial point costs one forward-mode Jacobian,
    which is kept for the next step when the trial is accepted."""
    m = pb.band_size
    r, jac, vals, spectra = _jac(thetas, pb)
    check_start(pb, vals, spectra, jac)
    done, message, history, iters = _start(vals, thetas, pb, progress, t_start)
    n = thetas.shape[0]
    lam = np.full(n, 1e-3)
    evals = 1
    for it in range(1, steps + 1):
        step = np.zeros_like(thetas)
        pred = np.zeros(n)
        for s in np.where(~done)[0]:
            a = jac[s].T @ jac[s]
            g = jac[s].T @ r[s]
            d = np.maximum(np.diag(a), 1e-12 * np.max(np.diag(a)))
            step[s] = -np.linalg.solve(a + lam[s] * np.diag(d), g)
            # decrease of the loss that the linearised model promises for the undamped
            # (Gauss-Newton) step: 0.5 g^T A^-1 g
            pred[s] = -0.5 * g @ np.linalg.lstsq(a, -g, rcond=None)[0] / m
        # The linear model promises less than `tolerance` of the loss, or a tiny step: done.
        conv = ~done & ((pred <= tolerance * vals) | (np.max(np.abs(step), axis=1) <= xtol))
        message[conv] = "converged (predicted decrease or step below tolerance)"
        done |= conv
        if done.all():
            break
        trial = thetas + step
        tr, tj, tv, _ = _jac(trial, pb)
        evals += 1
        acc = ~done & (tv < vals)
        thetas = np.where(acc[:, None], trial, thetas)
        r = np.where(acc[:, None], tr, r)
        jac = np.where(acc[:, None, None], tj, jac)
        vals = np.where(acc, tv, vals)
        lam = np.where(acc, lam / 3.0, lam * 4.0)
        stuck = ~done & ~acc & (lam > 1e6)
        iters[~done] = it
        message[stuck] = "converged (no damped step lowers the loss: noise floor)"
        done |= stuck
        history.append(vals.copy())
        if progress:
            _print(
                it, vals, thetas, pb.unknowns, t_start, f"  lambda {lam[int(np.argmin(vals))]:.1e}"
            )
        if done.all():
            break
    return thetas, vals, np.array(history), iters, evals, message


def run(optimiser, pb, thetas, **kw):
    """Run `optimiser` (one of `OPTIMISERS`) from the batch of starts `thetas`."""
    fn = levenberg_marquardt if optimiser == "levenberg-marquardt" else lbfgs_or_adam
    # optax's L-BFGS mixes int32 and int64 counters, which strict dtype promotion refuses:
    # run the optimiser under standard promotion (our own code is strict-clean).
    with jax.numpy_dtype_promotion("standard"):
        return fn(pb, thetas, optimiser=optimiser, **kw)
