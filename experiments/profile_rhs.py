"""Profile of the time solve's right-hand side: microseconds per part, steps per simulated
second, rejected steps (issue 20: "profile first").

The parts are the stages of `bearingjax.internal.vector_field`, each compiled alone and
called `--inner` times inside one `jax.lax.fori_loop` (a data dependency through the loop
carry keeps XLA from hoisting or removing it), so that the figure is the compiled work and
not Python's dispatch of one call (reported apart):

- `azimuths + waviness`: the ball azimuths and the waviness each ball sees (Eqs 1-6, 9);
- `groove distances + guess`: Eq 10's rigid motion and the linear prediction of the balls;
- `ball solve`: the balls' fixed-step corrected Newton (Eqs 11-20), all balls as one batch;
- `rotor loads`: Eq 21's sums over the balls;
- `bearing loads`: the four together (`bearing_loads_at`);
- `vector field`: the whole right-hand side (the loads, Eq 23's matrices, the scaling);
- the numpy reference's right-hand side (`bearingjax._reference.ReferenceRotor.rhs`), one call.

Then `simulate` over one and two `--span`s: the difference gives the wall time per simulated
second without a call's fixed part, the accepted and rejected steps, the vector-field
evaluations, the cost of a step, and so the share of the solve's time that the right-hand
side accounts for. Two cases: the paper's case 1 and the Monte Carlo benchmarks' 15-ball pair
at 20000 rpm.

Run: `python experiments/profile_rhs.py [--inner 1000] [--span 0.02]`. Prints a table per
case and writes `experiments/out/profile_rhs.json` atomically.
"""

import argparse
import sys
import time
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import _bench  # noqa: E402

import bearingjax as bj  # noqa: E402
import bearingjax.internal as bji  # noqa: E402
from bearingjax import _dynamics as dyn  # noqa: E402
from bearingjax import _reference  # noqa: E402
from bearingjax._ball import solve_balls  # noqa: E402
from bearingjax._bearing import rotor_load  # noqa: E402
from bearingjax._model import _concat  # noqa: E402
from bearingjax.io import write_json  # noqa: E402


def _pair_20k():
    """The Monte Carlo benchmarks' pair (experiments/benchmark_workers.py), with one sample of
    their waviness: inner race orders 2-20 and balls orders 2-4 at 0.1 um, oversize."""
    b = bj.BallBearing.from_mm(15, 11.112, 62.0, 0.52 * 11.112, 0.53 * 11.112, 0.12)
    rotor = bj.Rotor(mass=2.0, transverse_inertia=2e-2, polar_inertia=1e-3)
    sp = bj.Spindle.two_bearing(rotor, b, span=0.12, preload=500.0, speed_rpm=20000.0)
    rng = np.random.default_rng(2)
    orders = tuple(range(2, 21))
    wav = (
        bj.Waviness(
            15,
            inner_radial=bj.RaceWaviness(
                orders, jnp.full(len(orders), 0.1e-6), jnp.asarray(rng.uniform(0, 6.28, 19))
            ),
            balls=bj.BallWaviness.uniform(15, 3, 0.1e-6, seed=1),
            oversize=jnp.asarray(rng.normal(0.0, 0.1e-6, 15)),
        ),
        None,
    )
    return sp, wav


def _parts(model, wav):
    """The stages of the vector field as functions of `t` returning one scalar each."""
    sp = model.spindle
    nb = len(sp.bearings)
    signs = [jnp.asarray(x, float) for x in sp.contact_signs]
    sizes = [b.n_balls for b in sp.bearings]

    def stage_pert(t):
        per = []
        for k in range(nb):
            psi, c, s = dyn._azimuths(model.bearings[k], sp.bearings[k].n_balls, t)
            per.append((c, s, dyn._perturbation(model, k, t, psi, wav[k])))
        return per

    def stage_inputs(q, pert):
        inps, guesses = [], []
        for k in range(nb):
            c, s, p = pert[k]
            b, bm = sp.bearings[k], model.bearings[k]
            inp, g = dyn._inputs_and_guess(b, bm, sp.positions[k], signs[k], q, c, s, p, sp)
            inps.append(inp)
            guesses.append(g)
        return _concat(inps, sizes), _concat(guesses, sizes)

    ctxs = [bm.ctx for bm in model.bearings]
    corrs = [bm.corr for bm in model.bearings]
    ctx = model.ball_ctx if model.ball_ctx is not None else _concat(ctxs, sizes)
    corr = model.ball_corr if model.ball_corr is not None else _concat(corrs, sizes)

    def stage_balls(inp, guess):
        steps = model.newton_steps
        return solve_balls(inp, ctx, steps, guess=guess, jacobian="corrected", correction=corr)

    edges = np.cumsum([0] + sizes)

    def stage_loads(balls, pert):
        total = jnp.zeros(5)
        for k, (a, e) in enumerate(zip(edges[:-1], edges[1:])):
            bk = jax.tree_util.tree_map(lambda x, a=a, e=e: x[a:e], balls)
            c, s, _ = pert[k]
            b, bm = sp.bearings[k], model.bearings[k]
            total = total + rotor_load(
                b, bk, c, s, sp.positions[k], signs[k], bm.offset, sp.rotating
            )
        return total

    q0 = jnp.asarray([1e-7, -2e-7, 5e-8, 1e-6, -1e-6])
    pert0 = stage_pert(jnp.asarray(0.0))
    inp0, guess0 = stage_inputs(q0, pert0)
    balls0 = stage_balls(inp0, guess0)
    y0 = jnp.concatenate([q0 / dyn._scales()[0], jnp.zeros(5)])

    def total(tree):
        return sum(jnp.sum(x) for x in jax.tree_util.tree_leaves(tree))

    def nudge(tree, t):  # a t-dependence, so the loop cannot hoist the stage
        return jax.tree_util.tree_map(lambda x: x * (1 + 1e-12 * t), tree)

    return {
        "azimuths + waviness": lambda t: total(stage_pert(t)),
        "groove distances + guess": lambda t: total(stage_inputs(q0 * (1 + 1e-9 * t), pert0)),
        "ball solve": lambda t: total(stage_balls(nudge(inp0, t), guess0)),
        "rotor loads": lambda t: total(stage_loads(nudge(balls0, t), pert0)),
        "bearing loads": lambda t: total(bji.bearing_loads_at(model, t, q0, wav)[0]),
        "vector field": lambda t: jnp.sum(bji.vector_field(t, y0, (model, wav))),
    }


def _per_call_us(fn, inner, repeats):
    @jax.jit
    def loop(t0):
        def body(i, acc):
            # acc enters t, so no iteration can be hoisted out of the loop or dropped.
            return acc + fn(t0 + 1e-7 * i + 1e-30 * acc)

        return jax.lax.fori_loop(0, inner, body, jnp.zeros(()))

    jax.block_until_ready(loop(jnp.asarray(0.0)))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(loop(jnp.asarray(1e-4)))
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best / inner


def _one_call_us(model, wav, repeats=200):
    f = eqx.filter_jit(bji.vector_field)
    y = jnp.zeros(10)
    jax.block_until_ready(f(jnp.asarray(0.0), y, (model, wav)))
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(f(jnp.asarray(1e-4), y, (model, wav)))
        best = min(best, time.perf_counter() - t0)
    return 1e6 * best


def _simulate_cost(model, wav, span):
    """Best-of-3 wall times of simulate over `span` and `2 span`, and the longer result."""
    walls, res = [], None
    for s in (span, 2 * span):
        kw = dict(duration=s, transient=0.0, sample_rate=20_000.0, throw=False)
        jax.block_until_ready(bj.simulate(model, wav, **kw).q)
        best = np.inf
        for _ in range(3):
            t0 = time.perf_counter()
            res = bj.simulate(model, wav, **kw)
            jax.block_until_ready(res.q)
            best = min(best, time.perf_counter() - t0)
        walls.append(best)
    return walls, res


def profile(name, spindle, wav, args):
    model = bj.prepare(spindle, damping=bj.modal_damping(spindle, 0.02))
    rows, out = [], {}
    for part, fn in _parts(model, wav).items():
        out[part] = _per_call_us(fn, args.inner, args.repeats)
        rows.append([part, out[part]])
    out["vector field, one jitted call"] = _one_call_us(model, wav)
    rows.append(["vector field, one jitted call (dispatch)", out["vector field, one jitted call"]])
    ref = _reference.ReferenceRotor.from_model(model, wav)
    y = np.zeros(10)
    ref.rhs(0.0, y)
    n_np = 200
    t0 = time.perf_counter()
    for i in range(n_np):
        ref.rhs(1e-6 * i, y)
    out["numpy reference rhs"] = 1e6 * (time.perf_counter() - t0) / n_np
    rows.append(["numpy reference rhs (one call)", out["numpy reference rhs"]])
    walls, res = _simulate_cost(model, wav, args.span)
    per_s = (walls[1] - walls[0]) / args.span
    span2 = 2 * args.span
    steps, rej, nrhs = (int(x) for x in (res.steps, res.rejected_steps, res.rhs_evaluations))
    share = nrhs / span2 * out["vector field"] * 1e-6 / per_s
    out.update(
        span_s=args.span,
        simulate_wall_s=walls,
        wall_per_simulated_s=per_s,
        fixed_part_s=2 * walls[0] - walls[1],
        accepted_steps_per_s=steps / span2,
        rejected_steps_per_s=rej / span2,
        rhs_evaluations_per_s=nrhs / span2,
        us_per_step=1e6 * per_s / ((steps + rej) / span2),
        rhs_share_of_wall=share,
        balls=sum(b.n_balls for b in spindle.bearings),
        newton_steps=int(model.newton_steps),
    )
    print(f"\n{name}: {out['balls']} balls, {out['newton_steps']} Newton steps per ball solve")
    _bench.print_table(["part", "us per call"], rows, ["", ".2f"])
    print(
        f"simulate: {per_s:.2f} s of wall per simulated second (fixed part of a call "
        f"{out['fixed_part_s']:.3f} s); per simulated second {steps / span2:.0f} accepted and "
        f"{rej / span2:.0f} rejected steps, {nrhs / span2:.0f} right-hand sides, "
        f"{out['us_per_step']:.0f} us per step; the right-hand side (at its compiled cost "
        f"above) is {100 * share:.0f} % of the wall time"
    )
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--inner", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--span", type=float, default=0.02)
    args = ap.parse_args()
    prov = _bench.provenance()
    print(_bench.header("profile_rhs", prov))
    results = {
        "paper case 1": profile(
            "paper case 1 (16 + 16 balls, 10000 rpm)",
            bj.presets.jang_jeong_2004(),
            bj.presets.jang_jeong_2004_case(1),
            args,
        ),
    }
    sp, wav = _pair_20k()
    results["15-ball pair, 20000 rpm"] = profile("15-ball pair at 20000 rpm", sp, wav, args)
    path = Path(__file__).resolve().parent / "out" / "profile_rhs.json"
    write_json(path, {"provenance": _bench.finish(prov), "results": results})
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
