"""Benchmark: waviness identification (``bj.identify``) on twin experiments 1 and 2.

Twin experiments (``experiments/identify_twin.py``): "measured" magnitude spectra of the four
bearing-force channels ``Fz[0], Fx[0], Fz[1], Fx[1]`` simulated by bearingjax itself with 1 %
noise, a 0.03 s record at 10 kHz after 0.01 s of transient.

1. paper's case 1: left ball l=2 and right inner race l=16 amplitudes, start 50 % off;
2. four amplitudes across both bearings (left inner l=15, 17; right outer l=16, 17).

What is measured, in one process, on this machine's CPU (float64):

(a) wall time of each experiment for each optimiser: the first call (trace + compile + run;
    the first optimiser of the process pays for compiling, later ones may reuse the shared
    Jacobian program) and a second, warm call of the same structure; iterations, program
    evaluations, largest relative error against the truth;
(b) cost of one evaluation of the loss, of the loss and its gradient (reverse mode through
    Diffrax, checkpointed, and the implicit ball equilibria) and of the residual Jacobian
    (forward mode, one tangent per unknown; what Levenberg-Marquardt uses per iteration)
    relative to one forward evaluation, warm, best of ``--repeats``.

Targets (issue 4): experiment 1 converges in under 2 minutes, experiment 2 in under 10
minutes, the gradient costs at most 5 forward evaluations.

(c) with ``--optimistix``: optimistix's ``LevenbergMarquardt`` (``optx.least_squares``, the
    whole loop in one compiled program, forward-mode Jacobian) on the same residuals, from the
    same start, against ``identify``'s own Levenberg-Marquardt loop (first call and warm call,
    iterations, error).

Run: ``python experiments/benchmark_identify.py [--optimisers levenberg-marquardt,lbfgs]``
Writes ``experiments/out/benchmark_identify.json`` (atomically).
"""

import argparse
import sys
from pathlib import Path

import jax.numpy as jnp
import numpy as np

import bearingjax as bj
from bearingjax.internal import misfit

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import finish, header, load, print_table, provenance, timed  # noqa: E402
from identify_twin import experiment_1, experiment_2  # noqa: E402

OUT = Path(__file__).parent / "out"
TARGET_S = {1: 120.0, 2: 600.0}


def problem(model, meas, unk, template, transient):
    """The loss's pytree, exactly as ``identify`` builds it (all unknowns fitted)."""
    return misfit.make_problem(model, meas, template, unk, unk, transient, 2.0, 1e-3, 1e-7, 1e-9)


def optimistix_lm(model, meas, unk, template, initial, transient, steps=40):
    """optimistix Levenberg-Marquardt on identify's residuals: (first-call s, warm s,
    iterations, values)."""
    import diffrax
    import equinox as eqx
    import optimistix as optx

    pb = problem(model, meas, unk, template, transient)

    def residuals(theta, pb):
        spectra, _ = misfit.model_spectra(theta, pb, diffrax.ForwardMode())
        return misfit.residual_vector(spectra, pb, theta) / jnp.sqrt(float(pb.band_size))

    # y tolerance ~ identify's xtol (1e-5 in log amplitude); the f tolerance does not bind.
    solver = optx.LevenbergMarquardt(rtol=1e-8, atol=1e-5)

    @eqx.filter_jit
    def solve(theta0, pb):
        return optx.least_squares(
            residuals, solver, theta0, pb, options=dict(jac="fwd"), max_steps=steps, throw=False
        )

    t = timed(solve, jnp.log(jnp.asarray(initial)), pb, repeat=1)
    sol = t.out
    return t.first_s, t.best_s, int(sol.stats["num_steps"]), np.exp(np.asarray(sol.value))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--experiments", default="1,2")
    ap.add_argument("--optimisers", default="levenberg-marquardt,lbfgs")
    ap.add_argument("--duration", type=float, default=0.03)
    ap.add_argument("--transient", type=float, default=0.01)
    ap.add_argument("--sample-rate", type=float, default=10000.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--optimistix",
        action="store_true",
        help="also run optimistix's LevenbergMarquardt on the same residuals",
    )
    ap.add_argument("--no-costs", action="store_true", help="skip (b)")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    prov = provenance()
    print(header("benchmark_identify", prov), flush=True)
    model = bj.prepare(bj.presets.jang_jeong_2004())
    setups = {1: experiment_1, 2: experiment_2}
    rows, costs = [], []
    for e in [int(x) for x in args.experiments.split(",")]:
        meas, unk, template, initial, truth = setups[e](model, args)
        for opt in args.optimisers.split(","):
            for call in ("first", "warm"):
                out = bj.identify(
                    model,
                    meas,
                    unk,
                    template,
                    initial=initial,
                    transient=args.transient,
                    optimiser=opt,
                    progress=False,
                )
                err = float(np.max(np.abs(out.values - truth) / truth))
                rows.append(
                    {
                        "experiment": e,
                        "optimiser": opt,
                        "call": call,
                        "wall_s": out.wall_seconds,
                        "iterations": out.iterations,
                        "evaluations": out.evaluations,
                        "max_error": err,
                        "converged": out.converged,
                        "load": load(),
                    }
                )
                print(
                    f"  experiment {e} {opt:20s} {call:5s}: {out.wall_seconds:7.1f} s, "
                    f"{out.iterations:2d} iterations, {out.evaluations:2d} evaluations, "
                    f"max error {100 * err:.3f} %",
                    flush=True,
                )
        if args.optimistix:
            t1, t2, it, vals = optimistix_lm(model, meas, unk, template, initial, args.transient)
            for call, t in (("first", t1), ("warm", t2)):
                rows.append(
                    {
                        "experiment": e,
                        "optimiser": "optimistix-lm",
                        "call": call,
                        "wall_s": t,
                        "iterations": it,
                        "evaluations": it,
                        "max_error": float(np.max(np.abs(vals - truth) / truth)),
                        "converged": True,
                        "load": load(),
                    }
                )
                print(
                    f"  experiment {e} optimistix-lm        {call:5s}: {t:7.1f} s, {it:2d} "
                    f"steps, max error {100 * rows[-1]['max_error']:.3f} %",
                    flush=True,
                )
        if args.no_costs:
            continue
        # (b) cost of one evaluation of each program at the start point, warm
        pb = problem(model, meas, unk, template, args.transient)
        th = jnp.log(jnp.asarray(initial))[None]
        t_f = timed(lambda: misfit.forward(th, pb)[0], repeat=args.repeats).best_s
        t_g = timed(lambda: misfit.values_and_grads(th, pb)[:2], repeat=args.repeats).best_s
        t_j = timed(lambda: misfit.jacobians(th, pb)[:2], repeat=args.repeats).best_s
        costs.append(
            {
                "experiment": e,
                "unknowns": len(unk),
                "forward_s": t_f,
                "loss_and_gradient_s": t_g,
                "jacobian_s": t_j,
                "gradient_ratio": t_g / t_f,
                "jacobian_ratio": t_j / t_f,
            }
        )
        print(
            f"  experiment {e}: forward {t_f:.3f} s, loss+gradient {t_g:.3f} s "
            f"({t_g / t_f:.2f}x), Jacobian of {len(unk)} columns {t_j:.3f} s "
            f"({t_j / t_f:.2f}x)",
            flush=True,
        )

    def verdict(r):
        tgt = TARGET_S[r["experiment"]]
        ok = r["wall_s"] < tgt and r["converged"]
        return "" if r["call"] == "warm" else f"< {tgt:.0f} s: {'PASS' if ok else 'MISS'}"

    print()
    print_table(
        ("experiment", "optimiser", "call", "wall (s)", "iterations", "evaluations", "max error")
        + ("target",),
        [
            (r["experiment"], r["optimiser"], r["call"], r["wall_s"], r["iterations"])
            + (r["evaluations"], f"{100 * r['max_error']:.3f} %", verdict(r))
            for r in rows
        ],
        ("", "", "", ".1f", "", "", "", ""),
        markdown=True,
    )
    print()
    print_table(
        ("experiment", "unknowns", "forward (s)", "loss + gradient", "Jacobian (forward mode)")
        + ("target gradient <= 5x",),
        [
            (c["experiment"], c["unknowns"], c["forward_s"], f"{c['gradient_ratio']:.2f}x")
            + (f"{c['jacobian_ratio']:.2f}x", "PASS" if c["gradient_ratio"] <= 5 else "MISS")
            for c in costs
        ],
        ("", "", ".3f", "", "", ""),
        markdown=True,
    )
    bj.io.write_json(
        args.out / "benchmark_identify.json",
        {
            "runs": rows,
            "costs": costs,
            "args": vars(args) | {"out": str(args.out)},
            "provenance": finish(prov),
        },
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
