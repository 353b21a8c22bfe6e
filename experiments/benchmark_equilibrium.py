"""Benchmark: ball equilibrium of the paper's spindle (2 bearings x 16 balls, Jang & Jeong 2004).

Each JAX route computes the loads of both bearings on the rotor (Eq 10, the 32 ball equilibria
of Eqs 11-20, Eqs 21-22) for N = 1000 random small rotor states q inside ONE compiled
``lax.scan``, so that Python dispatch is not timed; "us/solve" = loop time / N (CPU, float64).

1. bearingjax vector-field path: ``bearing_loads_at(model, 0.0, q, None)`` with
   ``model = bj.prepare(spindle)``, what ``simulate`` evaluates at every right-hand side: all 32
   balls in one batch, linear warm start about the operating point, analytic Hertz Jacobian +
   constant correction, ``NEWTON_STEPS_DYNAMIC`` steps. The headline number.
2. Its gradient: ``jax.grad`` of ``sum(w * loads)`` w.r.t. q (reverse mode, implicit derivative).
3. bearingjax statics path: ``bj.bearing_loads(spindle, q, offsets)``, per bearing, cold start
   (``initial_guess``), exact Newton (forward-mode Jacobian), ``STATIC_NEWTON_STEPS`` steps.
4. optimistix reference: route 3 with ``solve_balls_optimistix`` (``optx.root_find``, Newton).
5. numpy (``bearingjax.internal.ReferenceRotor``, the independent reference model),
   vectorised over the 32 balls, in a Python loop over the same states (sequential, as the
   right-hand sides of an ODE solver are), two variants:
   (a) the SAME ALGORITHM as route 1 (linear warm start about the operating point, contact
   Jacobian + constant correction, same number of steps; the reference computes its own warm
   start and correction): the like-for-like baseline of the ">= 30x" target;
   (b) cold start + exact Newton by complex step, ``STATIC_NEWTON_STEPS`` steps, as route 3.
(The former PROTOTYPE row, one shared scalar ``BallContext`` for identical bearings, is what
``bearing_loads_at`` does since the speed issue: route 1 measures it.)

Compile times (trace+lower, XLA) are reported apart; timing is in interleaved rounds, one call
of each route per round, so that load from other processes hits all alike; best of rounds.

Run: ``python experiments/benchmark_equilibrium.py`` (~1-2 min); writes
``experiments/out/benchmark_equilibrium.json`` (atomically).
"""

import argparse
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import bearingjax as bj
from bearingjax.internal import (
    NEWTON_STEPS_DYNAMIC,
    ReferenceRotor,
    ball_azimuths,
    ball_inputs,
    context_from_bearing,
    rotor_load,
    solve_balls_optimistix,
)

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import clock, finish, format_table, header, provenance  # noqa: E402

STATIC_NEWTON_STEPS = (
    10  # the numpy route's fixed exact-Newton steps (a cold start converges in 6-8)
)

TARGET_US, TARGET_GRAD_RATIO, TARGET_NUMPY_SPEEDUP = 10.0, 3.0, 30.0
TARGET_US_SPEED_ISSUE = 5.0  # the speed issue's "one 32-ball solve under 5 us in a compiled loop"
OUT = Path(__file__).resolve().parent / "out" / "benchmark_equilibrium.json"
R1, R1G, R3, R4 = (
    "1 bearingjax vector-field path",
    "2 gradient of route 1 (reverse mode)",
    "3 bearingjax statics path (cold, exact Newton, per bearing)",
    "4 optimistix reference (statics path)",
)
NPW, NPC = (
    "5a numpy, same algorithm as route 1 (warm, corrected J)",
    "5b numpy, cold start + exact Newton (as route 3)",
)
OVERHEAD = "loop overhead (q -> 2q)"


def random_states(n, seed=0):
    """Rotor states q = (x, y, z, theta_x, theta_y): normal, 1e-6 m and 1e-5 rad."""
    rng = np.random.default_rng(seed)
    return np.concatenate([rng.normal(0.0, 1e-6, (n, 3)), rng.normal(0.0, 1e-5, (n, 2))], axis=1)


def compile_scan(body, qs, *args):
    """``qs -> stack([body(q, *args) for q in qs])`` as one lax.scan, lowered and compiled;
    returns (compiled, trace_lower_s, xla_compile_s)."""

    def loop(qs, *args):
        return jax.lax.scan(lambda c, q: (c, body(q, *args)), jnp.zeros(()), qs)[1]

    t0 = time.perf_counter()
    lowered = jax.jit(loop).lower(qs, *args)
    t1 = time.perf_counter()
    return lowered.compile(), t1 - t0, time.perf_counter() - t1


# ---- numpy: the reference model (bearingjax.internal.ReferenceRotor), two Newton settings -------
def np_loads(q, ref, warm):
    """Loads (bearings, 5) on the rotor and the max final scaled residual, for one state.

    `warm`: route 1's algorithm (linear prediction about the operating point, analytic contact
    Jacobian + constant correction, ``NEWTON_STEPS_DYNAMIC`` steps); otherwise route 3's (cold
    start, exact Jacobian by complex step, ``STATIC_NEWTON_STEPS`` steps)."""
    if warm:
        kw = dict(steps=NEWTON_STEPS_DYNAMIC, jacobian="corrected", start="warm")
    else:
        kw = dict(steps=STATIC_NEWTON_STEPS, jacobian="exact", start="cold")
    loads, _ = ref.loads(0.0, q, waviness=False, **kw)
    return loads, ref.last_residual


# ---- Utilities and main --------------------------------------------------------------------------
def loads_optimistix(sp, q, offsets):
    """``bj.bearing_loads(sp, q, offsets)[0]`` with ``solve_balls_optimistix``."""
    wi, wo = sp.race_speeds
    out = []
    for k, b in enumerate(sp.bearings):
        c, s = ball_azimuths(b.n_balls, 0.0)
        pos, sign = sp.positions[k], sp.contact_signs[k]
        inp = ball_inputs(b, q, c, s, pos, sign, offsets[k], rotating=sp.rotating)
        ctx = context_from_bearing(b, wi, wo, sp.centrifugal, sp.gyroscopic)
        out.append(
            rotor_load(
                b, solve_balls_optimistix(inp, ctx), c, s, pos, sign, offsets[k], sp.rotating
            )
        )
    return jnp.stack(out)


def rel_diffs(a, b):
    """(max elementwise |a-b|/|b|, max |a-b| / (max |b| of that load component))."""
    a, b = np.asarray(a), np.asarray(b)
    elem = np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
    return float(elem), float(np.max(np.abs(a - b) / np.max(np.abs(b), axis=0, keepdims=True)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=1000, help="rotor states per loop")
    ap.add_argument("--repeats", type=int, default=30, help="timing rounds of the JAX routes")
    ap.add_argument("--numpy-repeats", type=int, default=5, help="timing rounds of numpy")
    args = ap.parse_args(argv)
    t_start, prov, n = time.perf_counter(), provenance(), args.states
    print(header("benchmark_equilibrium", prov), flush=True)
    print(
        f"{jax.devices()[0].platform}; NEWTON_STEPS_DYNAMIC={NEWTON_STEPS_DYNAMIC}, "
        f"NEWTON_STEPS={STATIC_NEWTON_STEPS}",
        flush=True,
    )
    spindle = bj.presets.jang_jeong_2004()
    n_balls = sum(b.n_balls for b in spindle.bearings)
    t0 = time.perf_counter()
    model = jax.block_until_ready(bj.prepare(spindle))
    t_prepare, offsets = time.perf_counter() - t0, tuple(bm.offset for bm in model.bearings)
    print(f"bj.prepare(spindle): {t_prepare:.1f} s (once; includes the preload)", flush=True)
    qs = jnp.asarray(qs_np := random_states(n))
    w = jnp.asarray(np.random.default_rng(1).normal(size=(len(spindle.bearings), 5)))

    def r1(q, m):
        loads, ok = bj.bearing_loads_at(m, 0.0, q, None)
        return jnp.concatenate([loads.reshape(-1), ok[None].astype(float)])

    def r1_grad(q, m, w):
        return jax.grad(lambda q_: jnp.sum(w * bj.bearing_loads_at(m, 0.0, q_, None)[0]))(q)

    bodies = {
        OVERHEAD: (lambda q, m: 2.0 * q, (model,)),
        R1: (r1, (model,)),
        R1G: (r1_grad, (model, w)),
        R3: (lambda q, sp, o: bj.bearing_loads(sp, q, o)[0], (spindle, offsets)),
        R4: (lambda q, sp, o: loads_optimistix(sp, q, o), (spindle, offsets)),
    }
    print("compiling (model / spindle are traced arguments, as under eqx.filter_jit):", flush=True)
    routes = {}
    for name, (body, extra) in bodies.items():
        fn, tl, tc = compile_scan(body, qs, *extra)
        routes[name] = dict(fn=fn, args=(qs, *extra), trace_s=tl, compile_s=tc)
        print(f"  {name:60s} trace+lower {tl:4.1f} s, XLA compile {tc:4.1f} s", flush=True)

    out = {k: np.asarray(r["fn"](*r["args"])) for k, r in routes.items()}
    out1 = out[R1][:, :-1].reshape(n, -1, 5)
    converged = {
        name: bool(np.all(out[k][:, -1] == 1.0)) for name, k in (("route 1", R1),) if k in out
    }
    p = ReferenceRotor.from_model(model)
    npw, npw_res = zip(*(np_loads(q, p, True) for q in qs_np))
    npc, npc_res = zip(*(np_loads(q, p, False) for q in qs_np))
    agreement = {
        "route 1 vs route 3 (statics)": rel_diffs(out1, out[R3]),
        "route 4 (optimistix) vs route 3": rel_diffs(out[R4], out[R3]),
        "5a numpy (same algorithm) vs route 1": rel_diffs(np.stack(npw), out1),
        "5b numpy (cold, exact) vs route 3": rel_diffs(np.stack(npc), out[R3]),
    }

    print(
        f"timing: {args.repeats} interleaved rounds of {n} states per JAX route, "
        f"{args.numpy_repeats} for numpy ...",
        flush=True,
    )
    times = {k: [] for k in [*routes, NPW, NPC]}
    calls = {k: (lambda r=r: r["fn"](*r["args"]).block_until_ready()) for k, r in routes.items()}
    calls[NPW] = lambda: [np_loads(q, p, True) for q in qs_np]
    calls[NPC] = lambda: [np_loads(q, p, False) for q in qs_np]
    for k in routes:
        calls[k]()  # warm
    for i in range(max(args.repeats, args.numpy_repeats)):
        for k, call in calls.items():
            if i < (args.numpy_repeats if k in (NPW, NPC) else args.repeats):
                times[k].append(clock(call)[1])

    base = 1e6 * min(times[R1]) / n
    res = {
        k: {
            "best_us": 1e6 * min(v) / n,
            "median_us": 1e6 * float(np.median(v)) / n,
            "ratio_vs_route_1": 1e6 * min(v) / n / base,
            "rounds": len(v),
            "trace_lower_s": routes.get(k, {}).get("trace_s"),
            "compile_s": routes.get(k, {}).get("compile_s"),
        }
        for k, v in times.items()
    }

    order = [R1, R1G, R3, R4, NPW, NPC, OVERHEAD]
    print(
        f"\nBall equilibrium of the paper's spindle ({len(spindle.bearings)} bearings x "
        f"{spindle.bearings[0].n_balls} balls = {n_balls} balls), {n} rotor states, CPU float64"
    )
    table = [
        (
            k,
            v["best_us"],
            v["median_us"],
            "" if v["compile_s"] is None else f"{v['trace_lower_s']:.1f} + {v['compile_s']:.1f}",
        )
        for k, v in ((k, res[k]) for k in order if k in res)
    ]
    print(
        "\n".join(
            format_table(
                ("route", "us/solve best", "median", "compile s (trace+XLA)"),
                table,
                ("", ".2f", ".2f", ""),
                ratio=("x route 1", 1, 0),  # order[0] is route 1
            )
        )
    )
    g_ratio, np_speedup = res[R1G]["ratio_vs_route_1"], res[NPW]["ratio_vs_route_1"]
    targets = {
        f"route 1, all {n_balls} balls < {TARGET_US:g} us": (base, base < TARGET_US),
        f"route 1, all {n_balls} balls < {TARGET_US_SPEED_ISSUE:g} us (speed issue)": (
            base,
            base < TARGET_US_SPEED_ISSUE,
        ),
        f"gradient < {TARGET_GRAD_RATIO:g}x route 1": (g_ratio, g_ratio < TARGET_GRAD_RATIO),
        f"route 1 >= {TARGET_NUMPY_SPEEDUP:g}x faster than numpy 5a": (
            np_speedup,
            np_speedup >= TARGET_NUMPY_SPEEDUP,
        ),
    }
    print("\nTargets (issue), from the best-of times:")
    for k, (val, ok) in targets.items():
        print(f"  {'PASS' if ok else 'MISS'}  {k:52s} (measured {val:.2f})")
    print(
        f"  info  numpy 5b / route 1: {res[NPC]['ratio_vs_route_1']:.0f}x; numpy 5b / statics "
        f"path: {res[NPC]['best_us'] / res[R3]['best_us']:.0f}x; optimistix / statics path: "
        f"{res[R4]['best_us'] / res[R3]['best_us']:.2f}x"
    )
    print(
        f"\nConverged flag on all states: {converged}; numpy max scaled residual 5a "
        f"{max(npw_res):.1e}, 5b {max(npc_res):.1e} (tolerance 1e-9)"
    )
    print("Agreement of loads (max elementwise rel. diff, max diff / component scale):")
    for k, v in agreement.items():
        print(f"  {k:40s} {v[0]:.2e}, {v[1]:.2e}")
    prov = finish(prov)
    print(
        f"Setup: bj.prepare {t_prepare:.1f} s. Load average (1 min) "
        f"{prov['load_average_start'][0]:.2f} at start, {prov['load_average_end'][0]:.2f} at end, "
        f"on {prov['cpus']} shared CPUs; total {time.perf_counter() - t_start:.0f} s"
    )

    result = {
        "description": "us per solve of all balls of the paper's spindle; see the docstring",
        "states": n,
        "repeats": args.repeats,
        "numpy_repeats": args.numpy_repeats,
        "n_balls": n_balls,
        "newton_steps_dynamic": NEWTON_STEPS_DYNAMIC,
        "newton_steps_statics": STATIC_NEWTON_STEPS,
        "routes": res,
        "targets": {k: {"measured": v, "pass": bool(ok)} for k, (v, ok) in targets.items()},
        "converged_on_all_states": converged,
        "numpy_max_scaled_residual": {"5a": max(npw_res), "5b": max(npc_res)},
        "agreement": agreement,
        "offsets_m": [float(e) for e in offsets],
        "prepare_s": t_prepare,
        "provenance": prov,
        "total_s": time.perf_counter() - t_start,
    }
    bj.io.write_json(OUT, result)  # atomic
    print(f"wrote {OUT}")
    return result


if __name__ == "__main__":
    main()
