"""Benchmark: time simulation of the paper's case 1 (Jang & Jeong 2004, Section 3.3).

Case 1: left bearing ball waviness of order 2, right bearing inner race order 16, 1 um,
10000 rpm, 10 kN preload (``bj.presets.jang_jeong_2004()``, ``jang_jeong_2004_case(1)``),
started from the static preloaded equilibrium (transient 0), sampled at 20 kHz.

What is measured, in one run, on the CPU (float64):

(a) ``bj.simulate`` for several solver settings over ``--span`` (0.02 s) of simulated time:
    the first call (trace + compile + run) and warm calls (best of ``--repeats``) timed apart;
    wall seconds per simulated second; accepted + rejected steps; vector-field evaluations
    (``res.rhs_evaluations`` as reported by the library, and recounted from the solver's
    actual number of stages).
(b) The plain numpy implementation of the SAME equations, ``bearingjax.internal.ReferenceRotor``
    (independent of the library: it recomputes the Hertz constants, preload, operating point and
    stiffness from the inputs; ball equilibrium by Newton vectorised over all balls of both
    bearings, started from its own linear guess ``x0 + sens (d - d0)``, exact 2x2 Jacobian by
    complex step, ``--numpy-newton-steps`` steps), integrated by
    ``scipy.integrate.solve_ivp(method="RK45")`` at the same rtol/atol over the shorter
    ``--numpy-span``. Before timing, the numpy right-hand side is checked
    against ``bj.vector_field`` at random and on-trajectory states (must agree to < 1e-8), and
    the two responses are compared over the common span (left axial force).
(c) Accuracy: amplitude spectrum (Hann) of the left axial force over ``--span`` for every
    setting against a reference run (dopri8, rtol 1e-10, atol 1e-12):
    ``20 log10(max |A - A_ref| / max A_ref)`` dB re the strongest line. A line 80 dB below the
    strongest is resolved to 10 % when this error is below -100 dB.
(d) Throughput of ``eqx.filter_jit(jax.vmap(...))`` over batches of random-amplitude, random-phase
    waviness of the case-1 structure, ``--batch-span`` (0.01 s): wall time per sample against a
    single run of the same length.
(e) Gradient (``jax.grad``) of the AC power of the left axial force, ``sum (F_z - mean F_z)^2``,
    with respect to all waviness amplitudes (16 ball + 1 inner race) over ``--grad-span``
    against the forward evaluation of the same function (compile times apart); checked against
    a central finite difference along a random direction.
(f) A sanity check of each solver's dense output (what ``SaveAt(ts)`` samples) on y'' = -y:
    error at the output times against the error at the step points.

Timing: every route is compiled first (first call = trace + compile + run, reported apart), then
timed in interleaved rounds (best-of), since the machine may be shared.

A summary table gives the issue's figures (wall and process-CPU time: the machine is shared,
CPU time is steadier) with PASS/MISS per target (judged on wall time).

Run: ``python experiments/benchmark_simulate.py [--span 0.02] [--numpy-span 0.005] ...``
Writes ``experiments/out/benchmark_simulate.json`` (atomically: temp file + os.replace).
The machine may be shared: load averages are printed and stored; warm timings are best-of.
"""

import argparse
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from scipy.integrate import solve_ivp

import bearingjax as bj
import bearingjax.internal as bji

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _bench import clock, finish, format_table, header, load, provenance  # noqa: E402

OUT = Path(__file__).resolve().parent / "out" / "benchmark_simulate.json"

# Issue targets.
TARGET_S_PER_SIM_S = 2.0  # one simulated second of case 1 in <= 2 s wall
TARGET_NUMPY_SPEEDUP = 100.0  # >= 100x faster than numpy/scipy
TARGET_BATCH_FRACTION = 0.3  # batched cost per sample <= 0.3 x the single-run cost
TARGET_GRADIENT_RATIO = 3.0  # gradient <= 3x the forward solve

BASELINE = ("dopri8", 1e-7, 1e-9)  # the library's default
CONFIGS = [  # (solver, rtol, atol); --all-configs adds EXTRA_CONFIGS
    ("dopri8", 1e-7, 1e-9),
    ("dopri8", 1e-6, 1e-8),
    ("dopri8", 1e-5, 1e-7),
    ("tsit5", 1e-7, 1e-9),
]
EXTRA_CONFIGS = [
    ("tsit5", 1e-6, 1e-9),
    ("rkf45", 1e-7, 1e-9),
    ("dopri5", 1e-7, 1e-9),  # the same Dormand-Prince 5(4) pair as scipy's RK45
]
REFERENCE = ("dopri8", 1e-10, 1e-12)


def label(solver, rtol, atol):
    return f"{solver} rtol {rtol:.0e} atol {atol:.0e}"


def true_stages(solver) -> int:
    """New vector-field evaluations per step attempt (FSAL tableaus reuse the last stage)."""
    s = bji.get_solver(solver)
    tab = s.tableau
    n = len(tab.c) + 1
    return n - 1 if tab.fsal else n


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Case:
    """Paper case 1 on the prepared spindle, simulated from the static preloaded equilibrium
    (transient 0) with output at `sr` Hz."""

    model: bj.RotorModel
    wav: tuple
    sr: float

    def sim(self, solver, rtol, atol, duration, w=None, **kw):
        return bj.simulate(
            self.model,
            self.wav if w is None else w,
            duration=duration,
            transient=0.0,
            sample_rate=self.sr,
            solver=solver,
            rtol=rtol,
            atol=atol,
            **kw,
        )

    def samples(self, span):
        """Output samples over `span` and the integrated span (the last sample time, s)."""
        n = int(round(span * self.sr))
        return n, (n - 1) / self.sr


def spectrum_error_db(sig, ref, dt):
    a = bj.amplitude_spectrum(np.asarray(sig), dt).amplitudes
    a_ref = bj.amplitude_spectrum(np.asarray(ref), dt).amplitudes
    return float(20 * np.log10(max(np.max(np.abs(a - a_ref)), 1e-300) / np.max(a_ref)))


def dense_output_check(solvers):
    """Each solver on the harmonic oscillator y'' = -y over 10 s (rtol 1e-8, atol 1e-10): the
    maximum error of the dense output (SaveAt(ts), what bj.simulate samples) against the
    maximum error at the solver's own step points. A ratio >> 1 means a broken interpolant."""
    out = {}
    f = lambda t, y, a: jnp.stack([y[1], -y[0]])  # noqa: E731
    ts = jnp.linspace(0.0, 10.0, 1001)
    for name in solvers:
        kw = dict(
            terms=diffrax.ODETerm(f),
            solver=bji.get_solver(name),
            t0=0.0,
            t1=10.0,
            dt0=0.01,
            y0=jnp.array([1.0, 0.0]),
            max_steps=100_000,
            stepsize_controller=diffrax.PIDController(rtol=1e-8, atol=1e-10),
        )
        dense = diffrax.diffeqsolve(saveat=diffrax.SaveAt(ts=ts), **kw)
        steps = diffrax.diffeqsolve(saveat=diffrax.SaveAt(steps=True), **kw)
        n = int(steps.stats["num_accepted_steps"])
        e_dense = float(jnp.max(jnp.abs(dense.ys[:, 0] - jnp.cos(ts))))
        e_steps = float(jnp.max(jnp.abs(steps.ys[:n, 0] - jnp.cos(steps.ts[:n]))))
        out[name] = dict(dense_err=e_dense, step_err=e_steps, ratio=e_dense / e_steps, steps=n)
    return out


def dense_issues(dense):
    """(f) Solvers whose dense output is far less accurate than their step points."""
    return [
        f"{k}: dense output (SaveAt(ts), used for every sample of bj.simulate) is "
        f"{v['ratio']:.0f}x less accurate than the solution at the step points "
        f"({v['dense_err']:.1e} vs {v['step_err']:.1e} on y''=-y, rtol 1e-8)"
        for k, v in dense.items()
        if v["ratio"] > 100  # dopri8's 7th-order interpolant alone gives ~40x here
    ]


def random_case1(rng, z=16, lo=0.5e-6, hi=1.5e-6):
    """Case-1 structure with random amplitudes (uniform lo..hi) and phases (uniform 0..2 pi)."""
    left = bj.Waviness(
        z,
        balls=bj.BallWaviness(
            (2,),
            jnp.asarray(rng.uniform(lo, hi, (z, 1))),
            jnp.asarray(rng.uniform(0, 2 * np.pi, (z, 1))),
        ),
    )
    right = bj.Waviness(
        z,
        inner_radial=bj.RaceWaviness(
            (16,), jnp.asarray(rng.uniform(lo, hi, 1)), jnp.asarray(rng.uniform(0, 2 * np.pi, 1))
        ),
    )
    return (left, right)


def stack(trees):
    return jax.tree_util.tree_map(lambda *x: jnp.stack(x), *trees)


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--span", type=float, default=0.02, help="simulated time of (a), (c) (s)")
    ap.add_argument("--numpy-span", type=float, default=0.005, help="numpy/scipy span (s)")
    ap.add_argument("--batch-span", type=float, default=0.01, help="span of (d) (s)")
    ap.add_argument("--grad-span", type=float, default=0.01, help="span of (e) (s)")
    ap.add_argument("--batch-sizes", type=str, default="8,32")
    ap.add_argument("--sample-rate", type=float, default=20_000.0)
    ap.add_argument("--repeats", type=int, default=3, help="warm calls per setting (best-of)")
    ap.add_argument(
        "--numpy-newton-steps",
        type=int,
        default=3,
        help="exact-Jacobian Newton steps of the numpy ball solve from the linear "
        "guess (quadratic convergence: 2 already converge; every call is "
        "checked against the 1e-9 tolerance)",
    )
    ap.add_argument(
        "--numpy-repeats",
        type=int,
        default=2,
        help="timed numpy/scipy runs in the rounds (best-of, with the first run)",
    )
    ap.add_argument("--all-configs", action="store_true", help="also EXTRA_CONFIGS")
    ap.add_argument("--skip-numpy", action="store_true")
    ap.add_argument("--skip-batch", action="store_true")
    ap.add_argument("--skip-grad", action="store_true")
    ap.add_argument("--skip-untuned", action="store_true", help="skip (a0)")
    ap.add_argument("--out", type=Path, default=OUT)
    return ap.parse_args(argv)


# ---------------------------------------------------------------------------------------------
# The sections. Each returns its rows (dicts; keys starting with "_" are not written to the
# JSON) and the issues it met; the timing rounds fill in the warm figures of (a) and (b).
# ---------------------------------------------------------------------------------------------
def first_calls(args, case, configs):
    """(a) The first call (trace + compile + run) of every setting and of REFERENCE over
    ``--span``: steps and vector-field evaluations. Returns ``({label: row}, issues)``."""
    runs, issues = {}, []
    n_span, t1_span = case.samples(args.span)
    for cfg in configs + [REFERENCE]:
        solver, rtol, atol = cfg
        name = label(*cfg)
        res, t_first, _ = clock(lambda: case.sim(solver, rtol, atol, args.span))
        acc, rej = int(res.steps), int(res.rejected_steps)
        evals_true = (acc + rej) * true_stages(solver) + 1
        runs[name] = dict(
            solver=solver,
            rtol=rtol,
            atol=atol,
            span_s=t1_span,
            first_call_s=t_first,
            steps=acc,
            rejected_steps=rej,
            rhs_evaluations_reported=int(res.rhs_evaluations),
            rhs_evaluations_counted=evals_true,
            success=bool(res.success),
            reference=cfg == REFERENCE,
            warm_all_s=[],
            warm_cpu_all_s=[],
            _res=res,
        )
        print(
            f"(a) {name}: first call (compile + run) {t_first:.2f} s; {acc}+{rej} steps, "
            f"{evals_true} RHS evaluations (library reports {int(res.rhs_evaluations)}); "
            f"load {load()}",
            flush=True,
        )
        seen = any(m.startswith(f"SimulationResult.rhs_evaluations for {solver} ") for m in issues)
        if int(res.rhs_evaluations) != evals_true - 1 + n_span and not seen:
            issues.append(
                f"SimulationResult.rhs_evaluations for {solver} = num_steps x "
                f"{bji.solver_stages(solver)} + samples, but the {solver} tableau takes "
                f"{true_stages(solver)} new evaluations per step attempt ({true_stages(solver)} x "
                f"{acc + rej} + 1 = {evals_true} vector-field calls vs {int(res.rhs_evaluations)}"
                f" - {n_span} samples reported): bearingjax.internal.solver_stages is off for "
                f"{solver}"
            )
    return runs, issues


def scales():
    """The time solve's state scales (q, qdot) as numpy arrays."""
    return tuple(np.asarray(s) for s in bji.state_scales())


def rhs_check(args, case, nrot, base_res):
    """(b1) The numpy right-hand side and loads against ``bj.vector_field`` and
    ``bj.bearing_loads_at`` at random states and on the baseline's trajectory."""
    model, wav = case.model, case.wav
    vf = eqx.filter_jit(bj.vector_field)
    rng = np.random.default_rng(1)
    # Random states: q ~ 1 (um, urad), rates ~ 1 unit (1 um/ms) in scaled units; times in span.
    states = [
        (
            float(rng.uniform(0, args.span)),
            np.concatenate([rng.normal(0, 1.0, 5), rng.normal(0, 1.0, 5)]),
        )
        for _ in range(4)
    ]
    n_span, _ = case.samples(args.span)
    sq, sv = scales()
    for i in np.linspace(0, n_span - 1, 4).astype(int)[1:]:
        y = np.concatenate([np.asarray(base_res.q[i]) / sq, np.asarray(base_res.qdot[i]) / sv])
        states.append((float(base_res.ts[i]), y))
    rel_el, rel_norm, load_rel = [], [], []
    for t, y in states:
        f_np = nrot.rhs(t, y)
        f_bj = np.asarray(vf(jnp.asarray(t), jnp.asarray(y), (model, wav)))
        rel_el.append(float(np.max(np.abs(f_np - f_bj) / np.maximum(np.abs(f_bj), 1e-300))))
        rel_norm.append(float(np.max(np.abs(f_np - f_bj)) / np.max(np.abs(f_bj))))
        l_np, _ = nrot.loads(t, y[:5] * sq)
        l_bj, _ = bj.bearing_loads_at(model, jnp.asarray(t), jnp.asarray(y[:5] * sq), wav)
        l_bj = np.asarray(l_bj)
        load_rel.append(float(np.max(np.abs(l_np - l_bj) / np.max(np.abs(l_bj), axis=0))))
    check = dict(
        states=len(states),
        max_elementwise_rel=max(rel_el),
        max_normwise_rel=max(rel_norm),
        loads_max_rel_to_component_scale=max(load_rel),
        unconverged_numpy_calls=nrot.unconverged_calls,
        newton_steps=args.numpy_newton_steps,
    )
    print(
        f"(b) numpy RHS vs bj.vector_field at {len(states)} states: max elementwise rel diff "
        f"{max(rel_el):.2e}, normwise {max(rel_norm):.2e}; loads {max(load_rel):.2e} "
        f"[{'OK' if max(rel_el) < 1e-8 else 'FAIL (> 1e-8)'}]",
        flush=True,
    )
    return check


def spectrum_accuracy(runs, ref_res, dt):
    """(c) Every run's left axial force against REF's: ``({label: errors}, strongest line Hz)``,
    errors being the spectrum error in dB re the strongest line and the time error / p-p."""
    fz_ref = np.asarray(ref_res.axial_force(0))
    ptp_ref = float(np.ptp(fz_ref))
    errors = {}
    for name, r in runs.items():
        fz = np.asarray(r["_res"].axial_force(0))
        errors[name] = dict(
            spectrum_err_db=spectrum_error_db(fz, fz_ref, dt),
            time_err_rel_ptp=float(np.max(np.abs(fz - fz_ref)) / ptp_ref),
        )
    spec_ref = bj.amplitude_spectrum(fz_ref, dt)
    return errors, float(spec_ref.frequencies[np.argmax(spec_ref.amplitudes)])


def numpy_first_run(args, case, nrot, base_res, ref_res, base_name):
    """(b2) The first numpy/scipy solve over ``--numpy-span`` and its agreement with the
    baseline and REF. The row carries the solve (``_solve``) and its times for the rounds."""
    n_np, t1_np = case.samples(args.numpy_span)
    nrot.unconverged_calls = 0
    cfg_np = BASELINE
    print(
        f"(b) numpy/scipy solve_ivp RK45 rtol {cfg_np[1]:.0e} atol {cfg_np[2]:.0e} over "
        f"{t1_np:.4f} s ...",
        flush=True,
    )

    def numpy_solve(cfg=cfg_np):
        return solve_ivp(
            nrot.rhs,
            (0.0, t1_np),
            np.zeros(10),
            method="RK45",
            rtol=cfg[1],
            atol=cfg[2],
            dense_output=True,
            first_step=1e-7,
        )

    sol, t_first, cpu_first = clock(numpy_solve)
    unconverged = nrot.unconverged_calls
    ts_np = np.arange(n_np) / case.sr
    ys = sol.sol(ts_np)
    sq, _ = scales()
    fz_np = np.array([nrot.loads(t, ys[:5, i] * sq)[0][0, 2] for i, t in enumerate(ts_np)])
    accepted = len(sol.t) - 1
    ts_bj = np.asarray(base_res.ts)

    def agreement(res):
        fz_bj = np.interp(ts_np, ts_bj, np.asarray(res.axial_force(0)))
        return float(np.max(np.abs(fz_np - fz_bj)) / np.ptp(fz_bj))

    numpy_run = dict(
        method="scipy.integrate.solve_ivp RK45",
        rtol=cfg_np[1],
        atol=cfg_np[2],
        span_s=t1_np,
        nfev=int(sol.nfev),
        accepted_steps=accepted,
        rejected_steps_est=max(int(round((sol.nfev - 2) / 6 - accepted)), 0),
        status=int(sol.status),
        unconverged_numpy_calls=unconverged,
        load=load(),
        fz_left_maxdiff_rel_ptp_vs_baseline=agreement(base_res),
        fz_left_maxdiff_rel_ptp_vs_reference=agreement(ref_res),
        _solve=numpy_solve,
        _wall_all_s=[t_first],
        _cpu_all_s=[cpu_first],
    )
    print(
        f"    first run {t_first:.2f} s; unconverged ball solves {unconverged}; nfev "
        f"{sol.nfev}, {accepted} accepted steps; left F_z max diff / p-p vs bearingjax "
        f"{base_name}: {numpy_run['fz_left_maxdiff_rel_ptp_vs_baseline']:.2e}, vs reference: "
        f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_reference']:.2e}; load {load()}",
        flush=True,
    )
    return numpy_run


def timing_rounds(args, case, runs, numpy_run):
    """Warm calls of (a) and (b) in interleaved rounds (every bearingjax setting, then the
    numpy/scipy solve), so that load from other processes hits all routes alike; best-of per
    route. Fills in the warm figures of the rows of `runs` and `numpy_run`."""
    print(f"(a, b) {args.repeats} interleaved timing rounds ...", flush=True)
    for i in range(args.repeats):
        for r in runs.values():
            if r["reference"] and i > 0:
                continue
            cfg = (r["solver"], r["rtol"], r["atol"])
            _, t, cpu = clock(lambda: case.sim(*cfg, args.span))
            r["warm_all_s"].append(t)
            r["warm_cpu_all_s"].append(cpu)
        if numpy_run and i < args.numpy_repeats:
            _, t, cpu = clock(numpy_run["_solve"])
            numpy_run["_wall_all_s"].append(t)
            numpy_run["_cpu_all_s"].append(cpu)
        print(f"    round {i + 1}: load {load()}", flush=True)
    for name, r in runs.items():
        w, wc, t1_span = min(r["warm_all_s"]), min(r["warm_cpu_all_s"]), r["span_s"]
        r.update(
            warm_s=w,
            warm_cpu_s=wc,
            cpu_s_per_sim_s=wc / t1_span,
            steps_per_sim_s=(r["steps"] + r["rejected_steps"]) / t1_span,
            rhs_per_sim_s=r["rhs_evaluations_counted"] / t1_span,
            second_call_s=r["warm_all_s"][0],
            compile_s_est=r["first_call_s"] - w,
            s_per_sim_s=w / t1_span,
            us_per_rhs=1e6 * w / r["rhs_evaluations_counted"],
        )
        rounds = ", ".join(f"{x:.3f}" for x in r["warm_all_s"])
        print(
            f"    {name}: warm {w:.3f} s (rounds {rounds}) -> {w / t1_span:.2f} s per simulated s",
            flush=True,
        )
    if numpy_run:
        t_all, cpu_all = numpy_run["_wall_all_s"], numpy_run["_cpu_all_s"]
        t_np = min(t_all)
        numpy_run.update(
            wall_s=t_np,
            cpu_s=min(cpu_all),
            cpu_s_per_sim_s=min(cpu_all) / numpy_run["span_s"],
            wall_all_s=t_all,
            s_per_sim_s=t_np / numpy_run["span_s"],
            us_per_rhs=1e6 * t_np / numpy_run["nfev"],
        )
        rounds = ", ".join(f"{x:.2f}" for x in t_all)
        print(
            f"    numpy/scipy: {t_np:.2f} s (runs {rounds}) -> {numpy_run['s_per_sim_s']:.1f} s "
            f"per simulated s",
            flush=True,
        )


def numpy_at_target(args, runs, numpy_run, base_name):
    """(b3) The fastest setting that resolves lines 80 dB down, and numpy/scipy at its
    tolerance: ``(target setting's label, numpy row or None)``."""
    resolving = [n for n, r in runs.items() if not r["reference"] and r["spectrum_err_db"] < -100]
    target_name = min(resolving, key=lambda n: runs[n]["s_per_sim_s"]) if resolving else base_name
    if not numpy_run or target_name == base_name:
        return target_name, None
    tr_ = runs[target_name]
    cfg_t = (tr_["solver"], tr_["rtol"], tr_["atol"])
    t_t, cpu_t = [], []
    for _ in range(max(args.numpy_repeats, 1)):
        sol_t, t, cpu = clock(numpy_run["_solve"], cfg_t)
        t_t.append(t)
        cpu_t.append(cpu)
    numpy_target = dict(
        rtol=cfg_t[1],
        atol=cfg_t[2],
        span_s=numpy_run["span_s"],
        nfev=int(sol_t.nfev),
        wall_all_s=t_t,
        s_per_sim_s=min(t_t) / numpy_run["span_s"],
        cpu_s_per_sim_s=min(cpu_t) / numpy_run["span_s"],
    )
    print(
        f"(b3) numpy/scipy RK45 at rtol {cfg_t[1]:.0e} atol {cfg_t[2]:.0e} (the tolerance of "
        f"{target_name}): {min(t_t):.2f} s -> {numpy_target['s_per_sim_s']:.1f} s per "
        f"simulated s; load {load()}",
        flush=True,
    )
    return target_name, numpy_target


def untuned_scheduler(args, base, base_name):
    """(a0) The baseline with XLA's default CPU scheduler, in a subprocess: bearingjax sets
    --xla_cpu_enable_concurrency_optimized_scheduler=false before JAX starts
    (``bearingjax.internal.config``); the flag is per process. Returns ``(row or None, issues)``."""
    tuning = bji.config.XLA_CPU_TUNING
    code = (
        "import time, jax, bearingjax as bj, bearingjax.internal as bji\n"
        "m = bj.prepare(bj.presets.jang_jeong_2004()); w = bj.presets.jang_jeong_2004_case(1)\n"
        f"f = lambda: bj.simulate(m, w, duration={args.span!r}, transient=0.0, "
        f"sample_rate={args.sample_rate!r}, solver={BASELINE[0]!r}, rtol={BASELINE[1]!r}, "
        f"atol={BASELINE[2]!r})\n"
        "jax.block_until_ready(f().q); best = 1e9\n"
        f"for _ in range({args.repeats}):\n"
        "    t0 = time.perf_counter(); jax.block_until_ready(f().q)\n"
        "    best = min(best, time.perf_counter() - t0)\n"
        "print('UNTUNED', best, bji.config.XLA_CPU_TUNING)\n"
    )
    env = dict(os.environ, BEARINGJAX_XLA_CPU_TUNING="0")
    env["XLA_FLAGS"] = " ".join(
        f for f in env.get("XLA_FLAGS", "").split() if "concurrency_optimized" not in f
    )
    out_ = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1800
    )
    line = [x for x in out_.stdout.splitlines() if x.startswith("UNTUNED")]
    if not line:
        return None, [f"untuned subprocess failed: {out_.stderr[-400:]}"]
    w_u = float(line[0].split()[1])
    untuned = dict(
        warm_s=w_u,
        s_per_sim_s=w_u / base["span_s"],
        tuned_s_per_sim_s=base["s_per_sim_s"],
        speedup=w_u / base["warm_s"],
        tuning_in_parent=tuning,
    )
    print(
        f"(a0) {base_name} with XLA's default CPU scheduler (subprocess): "
        f"{untuned['s_per_sim_s']:.2f} s per simulated s, against "
        f"{untuned['tuned_s_per_sim_s']:.2f} with bearingjax's setting "
        f"({tuning}): {untuned['speedup']:.2f}x",
        flush=True,
    )
    return untuned, []


def batch_throughput(args, case, base_name):
    """(d) ``eqx.filter_jit(jax.vmap(...))`` over batches of random case-1 waviness against a
    single run, over ``--batch-span``: ``(single-run row, {batch size: row}, issues)``."""
    sim, sr, issues = case.sim, case.sr, []
    n_b, t1_b = case.samples(args.batch_span)
    r1, tf, _ = clock(lambda: sim(*BASELINE, args.batch_span))
    single_b = dict(
        span_s=t1_b,
        first_call_s=tf,
        warm_all_s=[],
        steps=int(r1.steps),
        rejected_steps=int(r1.rejected_steps),
    )
    print(f"(d) single run of {t1_b:.4f} s ({base_name}): first call {tf:.2f} s", flush=True)
    brng = np.random.default_rng(2024)
    batch, fns = {}, {}
    for bsize in [int(b) for b in args.batch_sizes.split(",") if b]:
        cases = [random_case1(brng) for _ in range(bsize)]
        ws = stack(cases)
        route = "bj.simulate"
        try:
            fn = eqx.filter_jit(
                jax.vmap(lambda w: sim(*BASELINE, args.batch_span, w=w, throw=False))
            )
            out, tf, _ = clock(fn, ws)
        except Exception as e:  # noqa: BLE001
            msg = f"jax.vmap(bj.simulate(..., throw=False)) failed: {type(e).__name__}: {e}"
            issues.append(msg[:400])
            print("    " + msg[:400], flush=True)
            route = "bearingjax.internal.simulate_impl"
            ts_b = jnp.arange(n_b, dtype=float) / sr
            ms = bji.default_max_steps(t1_b)
            adj = diffrax.RecursiveCheckpointAdjoint(checkpoints=max(ms // 16, 16))
            fn = eqx.filter_jit(
                jax.vmap(
                    lambda w: bji.simulate_impl(
                        case.model, w, ts_b, ts_b[-1], "dopri8", 1e-7, 1e-9, None, ms, adj, 1e-7
                    )
                )
            )
            out, tf, _ = clock(fn, ws)
        fns[bsize] = (fn, ws)
        # Member 0 against a single (unbatched) run of the same waviness.
        r0 = sim(*BASELINE, args.batch_span, w=cases[0])
        diff0 = float(
            np.max(np.abs(np.asarray(out.loads[0]) - np.asarray(r0.loads)))
            / np.max(np.abs(np.asarray(r0.loads)))
        )
        steps_b = np.asarray(out.steps)
        batch[bsize] = dict(
            route=route,
            span_s=t1_b,
            first_call_s=tf,
            warm_all_s=[],
            all_success=bool(np.all(np.asarray(out.success))),
            steps_mean=float(steps_b.mean()),
            steps_max=int(steps_b.max()),
            member0_vs_single_max_rel=diff0,
        )
        print(
            f"    batch {bsize} ({route}): first call {tf:.2f} s; steps mean "
            f"{steps_b.mean():.0f} max {steps_b.max()}; all success "
            f"{batch[bsize]['all_success']}; member 0 vs its single run {diff0:.1e}",
            flush=True,
        )
    for _ in range(args.repeats):  # interleaved rounds
        _, t, cpu = clock(lambda: sim(*BASELINE, args.batch_span))
        single_b["warm_all_s"].append(t)
        single_b.setdefault("warm_cpu_all_s", []).append(cpu)
        for bsize, (fn, ws) in fns.items():
            _, t, cpu = clock(fn, ws)
            batch[bsize]["warm_all_s"].append(t)
            batch[bsize].setdefault("warm_cpu_all_s", []).append(cpu)
    single_b["warm_s"] = min(single_b["warm_all_s"])
    single_b["warm_cpu_s"] = min(single_b["warm_cpu_all_s"])
    single_b["s_per_sim_s"] = single_b["warm_s"] / t1_b
    print(f"    single: warm {single_b['warm_s']:.3f} s", flush=True)
    for bsize, r in batch.items():
        tw = min(r["warm_all_s"])
        r.update(
            warm_s=tw,
            per_sample_s=tw / bsize,
            per_sample_s_per_sim_s=tw / bsize / t1_b,
            per_sample_over_single=(tw / bsize) / single_b["warm_s"],
            per_sample_over_single_cpu=(min(r["warm_cpu_all_s"]) / bsize) / single_b["warm_cpu_s"],
            load=load(),
        )
        print(
            f"    batch {bsize}: warm {tw:.3f} s -> {tw / bsize:.4f} s per sample = "
            f"{r['per_sample_over_single']:.2f} x single; load {load()}",
            flush=True,
        )
    return single_b, batch, issues


def gradient(args, case):
    """(e) ``jax.grad`` of the AC power of the left axial force w.r.t. the 17 waviness
    amplitudes over ``--grad-span``, against the forward evaluation (compile times apart) and a
    central finite difference along a random direction."""
    wav = case.wav
    _, t1_g = case.samples(args.grad_span)

    def loss(a_ball, a_inner):
        w = eqx.tree_at(
            lambda w: (w[0].balls.amplitudes, w[1].inner_radial.amplitudes),
            wav,
            (a_ball, a_inner),
        )
        res = case.sim(*BASELINE, args.grad_span, w=w, throw=False)
        fz = res.axial_force(0)
        return jnp.sum((fz - jnp.mean(fz)) ** 2)

    a_b0, a_i0 = wav[0].balls.amplitudes, wav[1].inner_radial.amplitudes
    f_fwd = eqx.filter_jit(loss)
    f_grad = eqx.filter_jit(jax.grad(loss, argnums=(0, 1)))
    print(f"(e) loss = sum (F_z[0] - mean)^2 over {t1_g:.4f} s: forward ...", flush=True)
    v0, tff, _ = clock(f_fwd, a_b0, a_i0)
    print(f"    forward first call {tff:.2f} s; gradient first call (compiles) ...", flush=True)
    g, tgf, _ = clock(f_grad, a_b0, a_i0)
    tfws, tgws, tfcs, tgcs = [], [], [], []
    for _ in range(args.repeats):  # interleaved rounds
        _, t, cpu = clock(f_fwd, a_b0, a_i0)
        tfws.append(t)
        tfcs.append(cpu)
        _, t, cpu = clock(f_grad, a_b0, a_i0)
        tgws.append(t)
        tgcs.append(cpu)
    tfw, tgw = min(tfws), min(tgws)
    # Central finite difference along a random direction (relative step 1e-4).
    drng = np.random.default_rng(7)
    d_b = jnp.asarray(drng.normal(size=a_b0.shape)) * a_b0
    d_i = jnp.asarray(drng.normal(size=a_i0.shape)) * a_i0
    h = 1e-4
    fp = float(f_fwd(a_b0 + h * d_b, a_i0 + h * d_i))
    fm = float(f_fwd(a_b0 - h * d_b, a_i0 - h * d_i))
    fd = (fp - fm) / (2 * h)
    ad = float(jnp.sum(g[0] * d_b) + jnp.sum(g[1] * d_i))
    grad_run = dict(
        span_s=t1_g,
        loss=float(v0),
        forward_first_s=tff,
        forward_warm_s=tfw,
        grad_first_s=tgf,
        grad_warm_s=tgw,
        grad_compile_s_est=tgf - tgw,
        forward_warm_all_s=tfws,
        grad_warm_all_s=tgws,
        grad_over_forward=tgw / tfw,
        grad_over_forward_cpu=min(tgcs) / min(tfcs),
        directional_ad=ad,
        directional_fd=fd,
        fd_rel_diff=abs(ad - fd) / max(abs(fd), 1e-300),
        all_finite=bool(
            np.all(np.isfinite(np.asarray(g[0]))) and np.all(np.isfinite(np.asarray(g[1])))
        ),
        load=load(),
    )
    print(
        f"    forward warm {tfw:.3f} s; gradient first {tgf:.2f} s, warm {tgw:.3f} s -> "
        f"{tgw / tfw:.2f} x forward; "
        f"directional derivative AD {ad:.6e} vs FD {fd:.6e} "
        f"(rel {grad_run['fd_rel_diff']:.1e});"
        f" load {load()}",
        flush=True,
    )
    return grad_run


# ---------------------------------------------------------------------------------------------
# The report
# ---------------------------------------------------------------------------------------------
@dataclass
class Results:
    """What the sections return, for the tables, the targets and the JSON."""

    runs: dict  # (a), with (c)'s errors and the warm figures of the rounds
    base_name: str
    target_name: str
    rhs_check: dict  # (b1)
    strongest: float  # (c): the strongest line of REF's spectrum, Hz
    numpy_run: dict | None  # (b2)
    numpy_target: dict | None  # (b3)
    untuned: dict | None  # (a0)
    single_b: dict | None  # (d)
    batch: dict  # (d)
    grad_run: dict | None  # (e)
    dense: dict  # (f)
    issues: list


REPORT_HEAD = [
    "route",
    "span s",
    "1st call s",
    "warm s",
    "s/sim-s",
    "steps acc+rej",
    "RHS evals (lib)",
    "us/RHS",
    "spec err dB",
    "t err/p-p",
    "ratio vs baseline",
]
REPORT_SPECS = ["", ".4f", ".2f", ".3f", ".2f", "", "", ".1f", ".1f", ".1e", ".1f"]


def np_spss(r: Results):
    """numpy/scipy's seconds per simulated second (NaN without it)."""
    return r.numpy_run["s_per_sim_s"] if r.numpy_run else float("nan")


def report_rows(r: Results):
    """The main table: one row per route (see REPORT_HEAD)."""
    nps, rows = np_spss(r), []
    for name, x in r.runs.items():
        ref = x["reference"]
        rows.append(
            (
                ("REF  " if ref else "bj   ") + name,
                x["span_s"],
                x["first_call_s"],
                x["warm_s"],
                x["s_per_sim_s"],
                f"{x['steps']}+{x['rejected_steps']}",
                f"{x['rhs_evaluations_counted']} ({x['rhs_evaluations_reported']})",
                x["us_per_rhs"],
                "(ref)" if ref else x["spectrum_err_db"],
                "(ref)" if ref else x["time_err_rel_ptp"],
                nps / x["s_per_sim_s"],
            )
        )
    if n := r.numpy_run:
        rows.append(
            (
                f"np   scipy RK45 rtol {n['rtol']:.0e} atol {n['atol']:.0e}",
                n["span_s"],
                None,
                n["wall_s"],
                nps,
                f"{n['accepted_steps']}+~{n['rejected_steps_est']}",
                f"{n['nfev']}",
                n["us_per_rhs"],
                None,
                n["fz_left_maxdiff_rel_ptp_vs_reference"],
                1.0,
            )
        )
    if s := r.single_b:
        rows.append(
            (
                f"bj   {r.base_name}, single",
                s["span_s"],
                s["first_call_s"],
                s["warm_s"],
                s["s_per_sim_s"],
                f"{s['steps']}+{s['rejected_steps']}",
                "",
                None,
                None,
                None,
                nps / s["s_per_sim_s"],
            )
        )
    for b, x in r.batch.items():
        rows.append(
            (
                f"bj   vmap batch {b} (random case-1 waviness), per sample",
                x["span_s"],
                x["first_call_s"],
                x["per_sample_s"],
                x["per_sample_s_per_sim_s"],
                f"mean {x['steps_mean']:.0f}",
                "",
                None,
                None,
                None,
                nps / x["per_sample_s_per_sim_s"],
            )
        )
    if g := r.grad_run:
        fwd, grd = g["forward_warm_s"] / g["span_s"], g["grad_warm_s"] / g["span_s"]
        rows.append(
            ("bj   loss sum (Fz[0]-mean)^2, forward", g["span_s"], g["forward_first_s"])
            + (g["forward_warm_s"], fwd, "", "", None, None, None, nps / fwd)
        )
        rows.append(
            ("bj   jax.grad of it wrt 17 amplitudes", g["span_s"], g["grad_first_s"])
            + (g["grad_warm_s"], grd, "", "", None, None, None, None)
        )
    return rows


def print_report(args, r: Results):
    """The main table and the notes under it."""
    print()
    print(
        f"Case 1 (Jang & Jeong 2004), transient 0, {args.sample_rate:g} Hz output, CPU "
        f"x{os.cpu_count()}; warm = best of {args.repeats}; ratio vs baseline = numpy/scipy "
        f"s-per-sim-s / row's"
    )
    print("\n".join(format_table(REPORT_HEAD, report_rows(r), REPORT_SPECS)))
    print(
        f"spec err dB: 20 log10(max|A - A_ref| / max A_ref) of the left axial force spectrum "
        f"(Hann, {1 / args.span:.0f} Hz bins) vs REF; strongest line at {r.strongest:.0f} Hz. "
        f"-80 dB lines resolved to 10 % where err < -100 dB: "
        + ", ".join(
            f"{n} [{'yes' if x['spectrum_err_db'] < -100 else 'no'}, {x['spectrum_err_db']:.0f} dB]"
            for n, x in r.runs.items()
            if not x["reference"]
        )
    )
    print(
        "t err/p-p: max |F_z[0] - F_z[0],REF| / peak-to-peak of REF over the span (the numpy "
        "row: over its shorter span, scipy's dense output at the same sample times)."
    )
    print(
        "RHS evals: recounted from the tableau (stages per step x attempts + 1); in brackets "
        "SimulationResult.rhs_evaluations (adds one per output sample)."
    )
    print(
        "Dense-output check (y'' = -y, 10 s, rtol 1e-8; max error at 1001 output times / at the "
        "step points): " + ", ".join(f"{k} {v['ratio']:.3g}" for k, v in r.dense.items())
    )


def targets(r: Results):
    """The issue's targets: ``{text: (measured, pass or None, unit)}``."""
    runs, base, best_name = r.runs, r.runs[r.base_name], r.target_name
    best = runs[best_name]
    out = {}
    out[f"one simulated second of case 1 <= {TARGET_S_PER_SIM_S:g} s wall ({r.base_name})"] = (
        base["s_per_sim_s"],
        base["s_per_sim_s"] <= TARGET_S_PER_SIM_S,
        "s",
    )
    out[
        f"  ... fastest setting resolving -80 dB lines ({best_name}, spec err "
        f"{best['spectrum_err_db']:.0f} dB)"
    ] = (best["s_per_sim_s"], best["s_per_sim_s"] <= TARGET_S_PER_SIM_S, "s")
    if r.numpy_target:
        sp_t = r.numpy_target["s_per_sim_s"] / best["s_per_sim_s"]
        out[f"  ... {TARGET_NUMPY_SPEEDUP:g}x numpy/scipy at that setting's rtol/atol"] = (
            sp_t,
            sp_t >= TARGET_NUMPY_SPEEDUP,
            "x",
        )
    if r.untuned:
        out["  (XLA's default CPU scheduler, subprocess: the gain of bearingjax's)"] = (
            r.untuned["speedup"],
            None,
            "x",
        )
    if r.numpy_run:
        sp_ = np_spss(r) / base["s_per_sim_s"]
        out[f">= {TARGET_NUMPY_SPEEDUP:g}x faster than numpy/scipy (same rtol/atol)"] = (
            sp_,
            sp_ >= TARGET_NUMPY_SPEEDUP,
            "x",
        )
        if label("dopri5", 1e-7, 1e-9) in runs:
            sp5 = np_spss(r) / runs[label("dopri5", 1e-7, 1e-9)]["s_per_sim_s"]
            out["  ... same method (bj dopri5 vs scipy RK45)"] = (
                sp5,
                sp5 >= TARGET_NUMPY_SPEEDUP,
                "x",
            )
    for b, x in r.batch.items():
        out[f"batch {b}: cost per sample <= {TARGET_BATCH_FRACTION:g} x single run"] = (
            x["per_sample_over_single"],
            x["per_sample_over_single"] <= TARGET_BATCH_FRACTION,
            "x",
        )
    if r.grad_run:
        out[f"gradient <= {TARGET_GRADIENT_RATIO:g}x forward solve"] = (
            r.grad_run["grad_over_forward"],
            r.grad_run["grad_over_forward"] <= TARGET_GRADIENT_RATIO,
            "x",
        )
    return out


def summary_rows(r: Results):
    """The issue's figures in one table: (what, wall, CPU, target text, PASS/MISS/"") with wall
    and process-CPU time (the machine is shared, CPU time is the steadier figure), judged on
    wall time."""
    b, rows = r.runs[r.base_name], []

    def add(what, wall, cpu=None, target="", ok=None):
        rows.append((what, wall, cpu, target, "" if ok is None else ("PASS" if ok else "MISS")))

    add(
        f"time solve, s per simulated s ({r.base_name})",
        f"{b['s_per_sim_s']:.2f}",
        f"{b['cpu_s_per_sim_s']:.2f}",
        f"<= {TARGET_S_PER_SIM_S:g}",
        b["s_per_sim_s"] <= TARGET_S_PER_SIM_S,
    )
    for n, x in r.runs.items():
        if n != r.base_name:
            tag = "REF" if x["reference"] else f"spec err {x['spectrum_err_db']:.0f} dB"
            add(f"  {n} ({tag})", f"{x['s_per_sim_s']:.2f}", f"{x['cpu_s_per_sim_s']:.2f}")
    add("  compile time apart (first call - warm), s", f"{b['compile_s_est']:.1f}")
    add("  steps (acc+rej) per simulated s", f"{b['steps_per_sim_s']:.0f}")
    add("  RHS evaluations per simulated s", f"{b['rhs_per_sim_s']:.0f}")
    add(
        "  us per RHS (whole solve / RHS count)",
        f"{b['us_per_rhs']:.1f}",
        f"{1e6 * b['warm_cpu_s'] / b['rhs_evaluations_counted']:.1f}",
    )
    if nr := r.numpy_run:
        add(
            f"numpy/scipy RK45 reference, s per simulated s ({nr['span_s']:g} s run)",
            f"{nr['s_per_sim_s']:.1f}",
            f"{nr['cpu_s_per_sim_s']:.1f}",
        )
        ratio = nr["s_per_sim_s"] / b["s_per_sim_s"]
        add(
            "  ratio numpy / bearingjax",
            f"{ratio:.0f}",
            f"{nr['cpu_s_per_sim_s'] / b['cpu_s_per_sim_s']:.0f}",
            f">= {TARGET_NUMPY_SPEEDUP:g}",
            ratio >= TARGET_NUMPY_SPEEDUP,
        )
        add(
            "  agreement: left F_z max diff / p-p (vs baseline, vs REF)",
            f"{nr['fz_left_maxdiff_rel_ptp_vs_baseline']:.1e}, "
            f"{nr['fz_left_maxdiff_rel_ptp_vs_reference']:.1e}",
        )
    if g := r.grad_run:
        add(
            f"gradient / forward ({g['span_s']:g} s, 17 amplitudes)",
            f"{g['grad_over_forward']:.2f}",
            f"{g['grad_over_forward_cpu']:.2f}",
            f"<= {TARGET_GRADIENT_RATIO:g}",
            g["grad_over_forward"] <= TARGET_GRADIENT_RATIO,
        )
    for n, x in r.batch.items():
        add(
            f"vmap batch {n}: per-sample cost / single run",
            f"{x['per_sample_over_single']:.2f}",
            f"{x['per_sample_over_single_cpu']:.2f}",
            f"<= {TARGET_BATCH_FRACTION:g}",
            x["per_sample_over_single"] <= TARGET_BATCH_FRACTION,
        )
    return rows


def checks_line(r: Results):
    """One line of the correctness checks: RHS, numpy agreement, batch member 0, gradient."""
    n, g = r.numpy_run, r.grad_run
    return (
        "Checks: numpy RHS vs bj.vector_field max rel diff "
        f"{r.rhs_check['max_elementwise_rel']:.1e} "
        f"({'OK' if r.rhs_check['max_elementwise_rel'] < 1e-8 else 'FAIL'}, < 1e-8 required)"
        + (
            f"; numpy vs bearingjax left F_z over {n['span_s']:g} s: max diff / p-p "
            f"{n['fz_left_maxdiff_rel_ptp_vs_baseline']:.1e} (baseline), "
            f"{n['fz_left_maxdiff_rel_ptp_vs_reference']:.1e} (REF)"
            if n
            else ""
        )
        + "".join(
            f"; batch {b} member 0 vs single {x['member0_vs_single_max_rel']:.1e}"
            for b, x in r.batch.items()
        )
        + (f"; gradient vs central FD {g['fd_rel_diff']:.1e}" if g else "")
    )


def public(row):
    """A row without its "_" keys (results, closures), for the JSON."""
    return None if row is None else {k: v for k, v in row.items() if not k.startswith("_")}


def result_json(args, r: Results, tgts, prov, total):
    return {
        "description": "case 1 time simulation: bearingjax solvers, numpy/scipy, vmap, grad; "
        "see the docstring of experiments/benchmark_simulate.py",
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "bearingjax_runs": {k: public(v) for k, v in r.runs.items()},
        "numpy_scipy": public(r.numpy_run),
        "numpy_scipy_at_target_tolerance": r.numpy_target,
        "target_setting": r.target_name,
        "untuned_xla_cpu_scheduler": r.untuned,
        "xla_cpu_tuning": bji.config.XLA_CPU_TUNING,
        "rhs_check": r.rhs_check,
        "dense_output_check": r.dense,
        "strongest_line_hz": r.strongest,
        "batch_single": r.single_b,
        "batch": {str(k): v for k, v in r.batch.items()},
        "gradient": r.grad_run,
        "targets": {
            k.strip(" ."): {"measured": v, "pass": None if ok is None else bool(ok), "unit": u}
            for k, (v, ok, u) in tgts.items()
        },
        "issues": r.issues,
        "provenance": prov,
        "total_s": total,
    }


def main(argv=None):
    args = parse_args(argv)
    t_start = time.perf_counter()
    prov = provenance()  # the library is imported now: this is the code that is timed
    print(header("benchmark_simulate", prov), flush=True)
    load_start = round(prov["load_average_start"][0], 2)

    spindle = bj.presets.jang_jeong_2004()
    model = bj.prepare(spindle)
    wav = bj.presets.jang_jeong_2004_case(1)
    jax.block_until_ready(model)
    case = Case(model, wav, args.sample_rate)
    nrot = bji.ReferenceRotor.from_model(model, wav, newton_steps=args.numpy_newton_steps)
    base_name, ref_name = label(*BASELINE), label(*REFERENCE)

    configs = CONFIGS + (EXTRA_CONFIGS if args.all_configs else [])
    runs, issues = first_calls(args, case, configs)  # (a); issues: API problems met on the way
    base_res, ref_res = runs[base_name]["_res"], runs[ref_name]["_res"]
    rhs = rhs_check(args, case, nrot, base_res)  # (b1)
    errors, strongest = spectrum_accuracy(runs, ref_res, 1.0 / args.sample_rate)  # (c)
    for name, e in errors.items():
        runs[name].update(e)
    numpy_run = None
    if not args.skip_numpy:  # (b2)
        numpy_run = numpy_first_run(args, case, nrot, base_res, ref_res, base_name)
    timing_rounds(args, case, runs, numpy_run)
    target_name, numpy_target = numpy_at_target(args, runs, numpy_run, base_name)  # (b3)
    untuned = None
    if not args.skip_untuned:  # (a0)
        untuned, more = untuned_scheduler(args, runs[base_name], base_name)
        issues += more
    single_b, batch = None, {}
    if not args.skip_batch:  # (d)
        single_b, batch, more = batch_throughput(args, case, base_name)
        issues += more
    grad_run = None if args.skip_grad else gradient(args, case)  # (e)
    dense = dense_output_check(sorted({c[0] for c in configs}))  # (f)
    issues += dense_issues(dense)
    r = Results(
        runs=runs,
        base_name=base_name,
        target_name=target_name,
        rhs_check=rhs,
        strongest=strongest,
        numpy_run=numpy_run,
        numpy_target=numpy_target,
        untuned=untuned,
        single_b=single_b,
        batch=batch,
        grad_run=grad_run,
        dense=dense,
        issues=issues,
    )

    print_report(args, r)
    tgts = targets(r)
    print()
    print(f"Summary (case 1; load average now {os.getloadavg()}, {os.cpu_count()} CPUs, shared):")
    print("\n".join(format_table(("figure", "wall", "CPU", "target", ""), summary_rows(r))))
    print()
    print("Targets (issue):")
    for k, (v, ok, unit) in tgts.items():
        tag = "    " if ok is None else ("PASS" if ok else "MISS")
        print(f"  {tag}  {k:72s} measured {v:.2f} {unit}")
    print()
    print(checks_line(r))
    if grad_run:
        print(
            f"Gradient: compile ~{grad_run['grad_compile_s_est']:.0f} s (forward "
            f"~{grad_run['forward_first_s'] - grad_run['forward_warm_s']:.0f} s)"
        )
    for m in issues:
        print(f"ISSUE: {m}")
    load_end = load()
    total = time.perf_counter() - t_start
    print(
        f"load average: start {load_start}, end {load_end} ({os.cpu_count()} CPUs, shared); "
        f"total {total:.0f} s"
    )
    result = result_json(args, r, tgts, finish(prov), total)
    bj.io.write_json(args.out, result)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
