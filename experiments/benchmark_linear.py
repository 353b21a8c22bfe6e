"""Benchmark and accuracy of the frequency-domain first-order path (``bj.linear_response``).

(a) Speed, on the paper's spindle (``bj.presets.jang_jeong_2004()``, 10000 rpm, 10 kN) with 20
    orders per waviness component on both bearings: inner and outer race, radial and axial,
    orders ``1`` and ``iZ - 1, iZ, iZ + 1`` (i = 1..6) and ``7Z - 1`` (every one of them gives a
    line, the most expensive case), ball waviness orders 1..20 with per-ball phases, and
    oversize. Random amplitudes (0-1 um) and phases per sample. Timed apart: ``linearise``
    (once per operating point: compile, then run), one response (compile, then warm best-of),
    a ``vmap`` over ``--batch`` samples (compile, then warm best-of), and the gradient of the
    sum of all line amplitudes of every channel w.r.t. all amplitudes and phases (per sample,
    vmapped). Microseconds per sample; the target is at most 1000 us per sample.
(b) ``--accuracy``: the linear response against ``bj.simulate`` (dopri8, rtol 1e-7 as the
    default; damped model as tests/test_linear.py; started on the linear steady state, then a
    discarded transient) for the paper's cases 1 and 2 (``bj.presets.jang_jeong_2004_case``) and a
    Table 3 mix, at 0.1, 0.3, 1 and 3 um: the worst relative error of the principal lines (those
    above 5 % of their channel's strongest, amplitudes from a least-squares fit of the time record
    at the known line frequencies) and the worst time-domain error relative to peak-to-peak.

Run: ``python experiments/benchmark_linear.py [--batch 1000] [--repeats 5] [--accuracy]``.
Writes ``experiments/out/benchmark_linear.json`` (atomically).
"""

import argparse
import os
import platform
import sys
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import bearingjax as bj

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import clock, finish, header, load, provenance, timed  # noqa: E402

Z = 16
RACE_ORDERS = (
    (1,) + tuple(o for i in range(1, 7) for o in (i * Z - 1, i * Z, i * Z + 1)) + (7 * Z - 1,)
)
BALL_ORDERS = tuple(range(1, 21))
assert len(RACE_ORDERS) == 20 and len(BALL_ORDERS) == 20


def random_waviness(rng, scale=1e-6):
    """One random sample of the 20-orders-per-component structure for one bearing."""

    def race():
        return bj.RaceWaviness(
            RACE_ORDERS,
            jnp.asarray(rng.uniform(0, scale, 20)),
            jnp.asarray(rng.uniform(0, 2 * np.pi, 20)),
        )

    balls = bj.BallWaviness(
        BALL_ORDERS,
        jnp.asarray(rng.uniform(0, scale, (Z, 20))),
        jnp.asarray(rng.uniform(0, 2 * np.pi, (Z, 20))),
    )
    return bj.Waviness(
        Z,
        inner_radial=race(),
        outer_radial=race(),
        inner_axial=race(),
        outer_axial=race(),
        balls=balls,
        oversize=jnp.asarray(rng.uniform(-scale, scale, Z)),
    )


def speed(args):
    rng = np.random.default_rng(0)
    model = bj.prepare(bj.presets.jang_jeong_2004())
    t = timed(lambda: bj.linearise(model), repeat=args.repeats)
    t_lin_first, t_lin, lin = t.first_s, t.best_s, t.out

    ws = (random_waviness(rng), random_waviness(rng))
    n_lines = int(bj.linear_response(lin, ws).frequencies.shape[0])

    single = eqx.filter_jit(lambda lin, ws: bj.linear_response(lin, ws, throw=False).loads)
    t = timed(single, lin, ws, repeat=args.repeats)
    t_single_first, t_single = t.first_s, t.best_s
    # The top-level call (checks, throw=True, result object) as a user makes it.
    t_top = timed(lambda: bj.linear_response(lin, ws).loads, repeat=args.repeats).best_s

    batch = [(random_waviness(rng), random_waviness(rng)) for _ in range(args.batch)]
    stacked = jax.tree_util.tree_map(lambda *x: jnp.stack(x), *batch)
    vm = eqx.filter_jit(jax.vmap(lambda ws: bj.linear_response(lin, ws, throw=False).loads))
    t = timed(vm, stacked, repeat=args.repeats)
    t_vmap_first, t_vmap = t.first_s, t.best_s

    def total(ws):
        res = bj.linear_response(lin, ws, throw=False)
        return jnp.sum(jnp.abs(res.loads)) + 1e6 * jnp.sum(jnp.abs(res.q))

    def grad_leaves(ws):
        def leaves(ws):
            return tuple(
                x
                for w in ws
                for x in (
                    w.inner_radial.amplitudes,
                    w.inner_radial.phases,
                    w.balls.amplitudes,
                    w.balls.phases,
                )
            )

        return jax.grad(lambda p: total(eqx.tree_at(leaves, ws, p)))(leaves(ws))

    gvm = eqx.filter_jit(jax.vmap(grad_leaves))
    t = timed(gvm, stacked, repeat=args.repeats)
    t_grad_first, t_grad = t.first_s, t.best_s

    us = 1e6
    rows = [
        ("linearise (once per operating point)", t_lin_first, t_lin * us, ""),
        ("one response, jitted", t_single_first, t_single * us, ""),
        ("one response, bj.linear_response (top level)", float("nan"), t_top * us, ""),
        (
            f"vmap over {args.batch}",
            t_vmap_first,
            t_vmap / args.batch * us,
            f"{t_vmap * 1e3:.1f} ms per batch",
        ),
        (
            f"gradient (race + ball amplitudes and phases), vmap over {args.batch}",
            t_grad_first,
            t_grad / args.batch * us,
            f"{t_grad * 1e3:.1f} ms per batch",
        ),
    ]
    print(
        f"\nSpeed: {n_lines} lines per sample (20 orders x 5 components x 2 bearings, oversize), "
        f"{args.batch} samples; CPU {platform.processor() or platform.machine()}, "
        f"load {load():.1f}"
    )
    print(f"{'what':66s} {'first call (s)':>14s} {'us/sample':>10s}")
    for name, first, warm, note in rows:
        print(f"{name:66s} {first:14.2f} {warm:10.1f}  {note}")
    return {
        "lines": n_lines,
        "batch": args.batch,
        "loadavg": os.getloadavg(),
        "rows": [dict(what=r[0], first_call_s=r[1], us_per_sample=r[2]) for r in rows],
    }


def accuracy(args):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_linear import compare_with_time_solve, damped_model, universal

    model = damped_model(bj.presets.jang_jeong_2004())
    lin = bj.linearise(model)

    def mix(a):
        amps = {
            ("inner_radial", 15): a,
            ("inner_radial", 17): a,
            ("outer_radial", 16): a,
            ("inner_axial", 16): a,
            ("ball", 2): a,
        }
        ov = np.zeros(Z)
        ov[3] = a
        right = {
            ("inner_radial", 1): a,
            ("inner_radial", 16): a,
            ("outer_axial", 16): a,
            ("ball", 2): a,
        }
        return universal(amps, phases_seed=4, oversize=ov), universal(right, phases_seed=5)

    cases = {
        "paper case 1": lambda a: bj.presets.jang_jeong_2004_case(1, amplitude=a),
        "paper case 2": lambda a: bj.presets.jang_jeong_2004_case(2, amplitude=a),
        "Table 3 mix": mix,
    }
    out = {}
    print(
        "\nAccuracy against bj.simulate (duration "
        f"{args.duration} s, transient {args.transient} s, {args.rate:g} Hz):"
    )
    print(
        f"{'case':14s} {'amplitude (um)':>14s} {'worst line rel. err':>20s} "
        f"{'time err / ptp':>15s} {'simulate (s)':>12s}"
    )
    for name, make in cases.items():
        for a in args.amplitudes:
            ws = make(a * 1e-6)
            res = bj.linear_response(lin, ws)
            sim, dt, _ = clock(
                lambda: bj.simulate(
                    model,
                    ws,
                    duration=args.duration,
                    transient=args.transient,
                    sample_rate=args.rate,
                    y0=res.state_at(0.0),
                )
            )
            line, err = compare_with_time_solve(res, sim)
            out[f"{name} {a} um"] = dict(line=line, time=err, simulate_s=dt)
            print(f"{name:14s} {a:14.1f} {line:20.2e} {err:15.2e} {dt:12.1f}", flush=True)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--batch", type=int, default=1000)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--accuracy", action="store_true", help="also run the time-solve comparison")
    p.add_argument("--no-speed", action="store_true")
    p.add_argument("--amplitudes", type=float, nargs="+", default=[0.1, 0.3, 1.0, 3.0])
    p.add_argument("--duration", type=float, default=0.05)
    p.add_argument("--transient", type=float, default=0.03)
    p.add_argument("--rate", type=float, default=20_000.0)
    args = p.parse_args()
    prov = provenance()
    print(header("benchmark_linear", prov), flush=True)
    result = {"jax": jax.__version__, "backend": jax.default_backend()}
    if not args.no_speed:
        result["speed"] = speed(args)
    if args.accuracy:
        result["accuracy"] = accuracy(args)
    result["provenance"] = finish(prov)
    path = Path(__file__).resolve().parent / "out" / "benchmark_linear.json"
    bj.io.write_json(path, result)
    print(f"\nwrote {path}")


if __name__ == "__main__":
    main()
