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
(b) The plain numpy implementation of the SAME equations, ``bearingjax._reference.ReferenceRotor``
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
import hashlib
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy
from scipy.integrate import solve_ivp

import bearingjax as bj
from bearingjax import _config, _dynamics
from bearingjax._reference import ReferenceRotor
from bearingjax._solvers import get_solver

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
    s = get_solver(solver)
    tab = s.tableau
    n = len(tab.c) + 1
    return n - 1 if tab.fsal else n


# ---------------------------------------------------------------------------------------------
# Helpers
# ---------------------------------------------------------------------------------------------
def git_state():
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "bearingjax"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.strip()
        diff = subprocess.run(
            ["git", "diff", "HEAD", "--", "bearingjax"], cwd=root, capture_output=True, timeout=10
        ).stdout
        untracked = subprocess.run(
            ["git", "ls-files", "--others", "--exclude-standard", "bearingjax"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout.split()
        return {
            "commit": commit,
            "bearingjax_dirty": bool(dirty),
            "bearingjax_diff_sha1": hashlib.sha1(diff).hexdigest() if diff else None,
            "bearingjax_untracked": untracked,
        }
    except Exception as e:  # noqa: BLE001
        return {"error": repr(e)}


def write_json_atomic(path: Path, obj):
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            json.dump(obj, f, indent=2)
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def load():
    return round(os.getloadavg()[0], 2)


def timed(fn, *a):
    """``(out, wall s)``; the process CPU time of the call is left in ``timed.cpu`` (s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn(*a)
    jax.block_until_ready(out)
    timed.cpu = time.process_time() - c0
    return out, time.perf_counter() - t0


timed.cpu = float("nan")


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
            solver=get_solver(name),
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


# ---------------------------------------------------------------------------------------------
def summary_table(runs, base_name, numpy_run, single_b, batch, grad_run):
    """The issue's figures in one table: wall and process-CPU time (the machine is shared, CPU
    time is the steadier figure), target and PASS/MISS (judged on wall time)."""
    b = runs[base_name]
    rows = []  # (what, wall, cpu, target text, pass or None)

    def add(what, wall, cpu=None, target="", ok=None):
        rows.append((what, wall, cpu, target, ok))

    add(
        f"time solve, s per simulated s ({base_name})",
        f"{b['s_per_sim_s']:.2f}",
        f"{b['cpu_s_per_sim_s']:.2f}",
        f"<= {TARGET_S_PER_SIM_S:g}",
        b["s_per_sim_s"] <= TARGET_S_PER_SIM_S,
    )
    for n, r in runs.items():
        if n != base_name:
            tag = "REF" if r["reference"] else f"spec err {r['spectrum_err_db']:.0f} dB"
            add(f"  {n} ({tag})", f"{r['s_per_sim_s']:.2f}", f"{r['cpu_s_per_sim_s']:.2f}")
    add("  compile time apart (first call - warm), s", f"{b['compile_s_est']:.1f}")
    add("  steps (acc+rej) per simulated s", f"{b['steps_per_sim_s']:.0f}")
    add("  RHS evaluations per simulated s", f"{b['rhs_per_sim_s']:.0f}")
    add(
        "  us per RHS (whole solve / RHS count)",
        f"{b['us_per_rhs']:.1f}",
        f"{1e6 * b['warm_cpu_s'] / b['rhs_evaluations_counted']:.1f}",
    )
    if numpy_run:
        add(
            f"numpy/scipy RK45 reference, s per simulated s ({numpy_run['span_s']:g} s run)",
            f"{numpy_run['s_per_sim_s']:.1f}",
            f"{numpy_run['cpu_s_per_sim_s']:.1f}",
        )
        ratio = numpy_run["s_per_sim_s"] / b["s_per_sim_s"]
        add(
            "  ratio numpy / bearingjax",
            f"{ratio:.0f}",
            f"{numpy_run['cpu_s_per_sim_s'] / b['cpu_s_per_sim_s']:.0f}",
            f">= {TARGET_NUMPY_SPEEDUP:g}",
            ratio >= TARGET_NUMPY_SPEEDUP,
        )
        add(
            "  agreement: left F_z max diff / p-p (vs baseline, vs REF)",
            f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_baseline']:.1e}, "
            f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_reference']:.1e}",
        )
    if grad_run:
        add(
            f"gradient / forward ({grad_run['span_s']:g} s, 17 amplitudes)",
            f"{grad_run['grad_over_forward']:.2f}",
            f"{grad_run['grad_over_forward_cpu']:.2f}",
            f"<= {TARGET_GRADIENT_RATIO:g}",
            grad_run["grad_over_forward"] <= TARGET_GRADIENT_RATIO,
        )
    for n, r in batch.items():
        add(
            f"vmap batch {n}: per-sample cost / single run",
            f"{r['per_sample_over_single']:.2f}",
            f"{r['per_sample_over_single_cpu']:.2f}",
            f"<= {TARGET_BATCH_FRACTION:g}",
            r["per_sample_over_single"] <= TARGET_BATCH_FRACTION,
        )
    head = ("figure", "wall", "CPU", "target", "")
    cells = [
        (w, v, "" if c is None else c, t, "" if ok is None else ("PASS" if ok else "MISS"))
        for w, v, c, t, ok in rows
    ]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
    print()
    print(f"Summary (case 1; load average now {os.getloadavg()}, {os.cpu_count()} CPUs, shared):")
    fmt = lambda cs: " | ".join(  # noqa: E731
        x.ljust(w) if i == 0 else x.rjust(w) for i, (x, w) in enumerate(zip(cs, widths))
    )
    print(fmt(head))
    print("-" * len(fmt(head)))
    for c in cells:
        print(fmt(c))


def main(argv=None):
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
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    load_start = load()
    git_at_start = git_state()  # the library is imported now: this is the code that is timed
    sr = args.sample_rate
    print(
        f"benchmark_simulate: jax {jax.__version__}, diffrax {diffrax.__version__}, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()}; bearingjax at "
        f"{str(git_at_start.get('commit'))[:7]}"
        f"{' + uncommitted changes' if git_at_start.get('bearingjax_dirty') else ''}",
        flush=True,
    )

    spindle = bj.presets.jang_jeong_2004()
    model = bj.prepare(spindle)
    wav = bj.presets.jang_jeong_2004_case(1)
    jax.block_until_ready(model)
    issues = []  # API problems met on the way (also printed)

    def sim(solver, rtol, atol, duration, w=wav, **kw):
        return bj.simulate(
            model,
            w,
            duration=duration,
            transient=0.0,
            sample_rate=sr,
            solver=solver,
            rtol=rtol,
            atol=atol,
            **kw,
        )

    # ---- (b1) numpy right-hand side against bj.vector_field ----------------------------------
    steps_np = args.numpy_newton_steps
    nrot = ReferenceRotor.from_model(model, wav, newton_steps=steps_np)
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

    # ---- (a) bearingjax, solver settings ----------------------------------------------------
    configs = CONFIGS + (EXTRA_CONFIGS if args.all_configs else [])
    runs = {}
    n_span = int(round(args.span * sr))
    t1_span = (n_span - 1) / sr  # integrated span (the last sample time)
    all_cfgs = configs + [REFERENCE]
    for cfg in all_cfgs:
        solver, rtol, atol = cfg
        name = label(*cfg)
        res, t_first = timed(lambda: sim(solver, rtol, atol, args.span))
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
                f"{_dynamics._stages(solver)} + samples, but the {solver} tableau takes "
                f"{true_stages(solver)} new evaluations per step attempt ({true_stages(solver)} x "
                f"{acc + rej} + 1 = {evals_true} vector-field calls vs {int(res.rhs_evaluations)}"
                f" - {n_span} samples reported): _dynamics._stages is off for {solver}"
            )
    base_name = label(*BASELINE)
    ref_name = label(*REFERENCE)
    base_res = runs[base_name]["_res"]
    ref_res = runs[ref_name]["_res"]
    dt = 1.0 / sr

    # ---- (b1 cont.) RHS check at random and on-trajectory states ------------------------------
    sq, sv = _dynamics._Q_SCALE, _dynamics._Q_SCALE * _dynamics._W0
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
    rhs_check = dict(
        states=len(states),
        max_elementwise_rel=max(rel_el),
        max_normwise_rel=max(rel_norm),
        loads_max_rel_to_component_scale=max(load_rel),
        unconverged_numpy_calls=nrot.unconverged_calls,
        newton_steps=steps_np,
    )
    print(
        f"(b) numpy RHS vs bj.vector_field at {len(states)} states: max elementwise rel diff "
        f"{max(rel_el):.2e}, normwise {max(rel_norm):.2e}; loads {max(load_rel):.2e} "
        f"[{'OK' if max(rel_el) < 1e-8 else 'FAIL (> 1e-8)'}]",
        flush=True,
    )

    # ---- (c) accuracy of the spectra ------------------------------------------------------
    fz_ref = np.asarray(ref_res.axial_force(0))
    ptp_ref = float(np.ptp(fz_ref))
    for name, r in runs.items():
        fz = np.asarray(r["_res"].axial_force(0))
        r["spectrum_err_db"] = spectrum_error_db(fz, fz_ref, dt)
        r["time_err_rel_ptp"] = float(np.max(np.abs(fz - fz_ref)) / ptp_ref)
    spec_ref = bj.amplitude_spectrum(fz_ref, dt)
    a_ref = spec_ref.amplitudes
    strongest = float(spec_ref.frequencies[np.argmax(a_ref)])

    # ---- (b2) numpy/scipy solve -------------------------------------------------------------
    numpy_run = None
    if not args.skip_numpy:
        n_np = int(round(args.numpy_span * sr))
        t1_np = (n_np - 1) / sr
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

        t0, c0 = time.perf_counter(), time.process_time()
        sol = numpy_solve()
        t_all = [time.perf_counter() - t0]
        cpu_all = [time.process_time() - c0]
        unconverged = nrot.unconverged_calls
        ts_np = np.arange(n_np) / sr
        ys = sol.sol(ts_np)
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
        )
        print(
            f"    first run {t_all[0]:.2f} s; unconverged ball solves {unconverged}; nfev "
            f"{sol.nfev}, {accepted} accepted steps; left F_z max diff / p-p vs bearingjax "
            f"{base_name}: {numpy_run['fz_left_maxdiff_rel_ptp_vs_baseline']:.2e}, vs reference: "
            f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_reference']:.2e}; load {load()}",
            flush=True,
        )

    # ---- timing rounds for (a) and (b), interleaved ----------------------------------------
    # Warm calls in interleaved rounds (every bearingjax setting, then the numpy/scipy solve),
    # so that load from other processes hits all routes alike; best-of per route.
    print(f"(a, b) {args.repeats} interleaved timing rounds ...", flush=True)
    for i in range(args.repeats):
        for cfg in all_cfgs:
            if cfg == REFERENCE and i > 0:
                continue
            _, t = timed(lambda: sim(*cfg, args.span))
            runs[label(*cfg)]["warm_all_s"].append(t)
            runs[label(*cfg)]["warm_cpu_all_s"].append(timed.cpu)
        if numpy_run and i < args.numpy_repeats:
            t0, c0 = time.perf_counter(), time.process_time()
            numpy_solve()
            t_all.append(time.perf_counter() - t0)
            cpu_all.append(time.process_time() - c0)
        print(f"    round {i + 1}: load {load()}", flush=True)
    for name, r in runs.items():
        w = min(r["warm_all_s"])
        wc = min(r["warm_cpu_all_s"])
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

    # ---- (b3) the fastest setting that resolves lines 80 dB down, numpy at its tolerance -----
    resolving = [n for n, r in runs.items() if not r["reference"] and r["spectrum_err_db"] < -100]
    target_name = min(resolving, key=lambda n: runs[n]["s_per_sim_s"]) if resolving else base_name
    numpy_target = None
    if numpy_run and target_name != base_name:
        tr_ = runs[target_name]
        cfg_t = (tr_["solver"], tr_["rtol"], tr_["atol"])
        t_t, cpu_t = [], []
        for _ in range(max(args.numpy_repeats, 1)):
            t0, c0 = time.perf_counter(), time.process_time()
            sol_t = numpy_solve(cfg_t)
            t_t.append(time.perf_counter() - t0)
            cpu_t.append(time.process_time() - c0)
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

    # ---- (a0) the baseline with XLA's default CPU scheduler, in a subprocess ---------------
    # bearingjax sets --xla_cpu_enable_concurrency_optimized_scheduler=false before JAX starts
    # (bearingjax/_config.py); the flag is per process, so the comparison runs in a child.
    untuned = None
    if not args.skip_untuned:
        code = (
            "import time, jax, bearingjax as bj\n"
            "m = bj.prepare(bj.presets.jang_jeong_2004()); w = bj.presets.jang_jeong_2004_case(1)\n"
            f"f = lambda: bj.simulate(m, w, duration={args.span!r}, transient=0.0, "
            f"sample_rate={sr!r}, solver={BASELINE[0]!r}, rtol={BASELINE[1]!r}, "
            f"atol={BASELINE[2]!r})\n"
            "jax.block_until_ready(f().q); best = 1e9\n"
            f"for _ in range({args.repeats}):\n"
            "    t0 = time.perf_counter(); jax.block_until_ready(f().q)\n"
            "    best = min(best, time.perf_counter() - t0)\n"
            "print('UNTUNED', best, bj._config.XLA_CPU_TUNING)\n"
        )
        env = dict(os.environ, BEARINGJAX_XLA_CPU_TUNING="0")
        env["XLA_FLAGS"] = " ".join(
            f for f in env.get("XLA_FLAGS", "").split() if "concurrency_optimized" not in f
        )
        out_ = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=1800
        )
        line = [x for x in out_.stdout.splitlines() if x.startswith("UNTUNED")]
        if line:
            w_u = float(line[0].split()[1])
            untuned = dict(
                warm_s=w_u,
                s_per_sim_s=w_u / t1_span,
                tuned_s_per_sim_s=runs[base_name]["s_per_sim_s"],
                speedup=w_u / runs[base_name]["warm_s"],
                tuning_in_parent=_config.XLA_CPU_TUNING,
            )
            print(
                f"(a0) {base_name} with XLA's default CPU scheduler (subprocess): "
                f"{untuned['s_per_sim_s']:.2f} s per simulated s, against "
                f"{untuned['tuned_s_per_sim_s']:.2f} with bearingjax's setting "
                f"({_config.XLA_CPU_TUNING}): {untuned['speedup']:.2f}x",
                flush=True,
            )
        else:
            issues.append(f"untuned subprocess failed: {out_.stderr[-400:]}")

    # ---- (d) vmapped batch ------------------------------------------------------------------
    batch = {}
    single_b = None
    n_b = int(round(args.batch_span * sr))
    t1_b = (n_b - 1) / sr
    if not args.skip_batch:
        r1, tf = timed(lambda: sim(*BASELINE, args.batch_span))
        single_b = dict(
            span_s=t1_b,
            first_call_s=tf,
            warm_all_s=[],
            steps=int(r1.steps),
            rejected_steps=int(r1.rejected_steps),
        )
        print(f"(d) single run of {t1_b:.4f} s ({base_name}): first call {tf:.2f} s", flush=True)
        brng = np.random.default_rng(2024)
        fns = {}
        for bsize in [int(b) for b in args.batch_sizes.split(",") if b]:
            cases = [random_case1(brng) for _ in range(bsize)]
            ws = stack(cases)
            route = "bj.simulate"
            try:
                fn = eqx.filter_jit(
                    jax.vmap(lambda w: sim(*BASELINE, args.batch_span, w=w, throw=False))
                )
                out, tf = timed(fn, ws)
            except Exception as e:  # noqa: BLE001
                msg = f"jax.vmap(bj.simulate(..., throw=False)) failed: {type(e).__name__}: {e}"
                issues.append(msg[:400])
                print("    " + msg[:400], flush=True)
                route = "_dynamics._simulate_impl"
                ts_b = jnp.arange(n_b, dtype=float) / sr
                ms = _dynamics.default_max_steps(t1_b)
                adj = diffrax.RecursiveCheckpointAdjoint(checkpoints=max(ms // 16, 16))
                fn = eqx.filter_jit(
                    jax.vmap(
                        lambda w: _dynamics._simulate_impl(
                            model, w, ts_b, ts_b[-1], "dopri8", 1e-7, 1e-9, None, ms, adj, 1e-7
                        )
                    )
                )
                out, tf = timed(fn, ws)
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
            single_b["warm_all_s"].append(timed(lambda: sim(*BASELINE, args.batch_span))[1])
            single_b.setdefault("warm_cpu_all_s", []).append(timed.cpu)
            for bsize, (fn, ws) in fns.items():
                batch[bsize]["warm_all_s"].append(timed(fn, ws)[1])
                batch[bsize].setdefault("warm_cpu_all_s", []).append(timed.cpu)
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
                per_sample_over_single_cpu=(min(r["warm_cpu_all_s"]) / bsize)
                / single_b["warm_cpu_s"],
                load=load(),
            )
            print(
                f"    batch {bsize}: warm {tw:.3f} s -> {tw / bsize:.4f} s per sample = "
                f"{r['per_sample_over_single']:.2f} x single; load {load()}",
                flush=True,
            )

    # ---- (e) gradient ---------------------------------------------------------------------
    grad_run = None
    if not args.skip_grad:
        n_g = int(round(args.grad_span * sr))
        t1_g = (n_g - 1) / sr

        def loss(a_ball, a_inner):
            w = eqx.tree_at(
                lambda w: (w[0].balls.amplitudes, w[1].inner_radial.amplitudes),
                wav,
                (a_ball, a_inner),
            )
            res = sim(*BASELINE, args.grad_span, w=w, throw=False)
            fz = res.axial_force(0)
            return jnp.sum((fz - jnp.mean(fz)) ** 2)

        a_b0, a_i0 = wav[0].balls.amplitudes, wav[1].inner_radial.amplitudes
        f_fwd = eqx.filter_jit(loss)
        f_grad = eqx.filter_jit(jax.grad(loss, argnums=(0, 1)))
        print(f"(e) loss = sum (F_z[0] - mean)^2 over {t1_g:.4f} s: forward ...", flush=True)
        v0, tff = timed(f_fwd, a_b0, a_i0)
        print(f"    forward first call {tff:.2f} s; gradient first call (compiles) ...", flush=True)
        g, tgf = timed(f_grad, a_b0, a_i0)
        tfws, tgws, tfcs, tgcs = [], [], [], []
        for _ in range(args.repeats):  # interleaved rounds
            tfws.append(timed(f_fwd, a_b0, a_i0)[1])
            tfcs.append(timed.cpu)
            tgws.append(timed(f_grad, a_b0, a_i0)[1])
            tgcs.append(timed.cpu)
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

    # ---- (f) dense-output sanity check of each solver ------------------------------------
    dense = dense_output_check(sorted({c[0] for c in configs}))
    for k, v in dense.items():
        if v["ratio"] > 100:  # dopri8's 7th-order interpolant alone gives ~40x here
            issues.append(
                f"{k}: dense output (SaveAt(ts), used for every sample of bj.simulate) is "
                f"{v['ratio']:.0f}x less accurate than the solution at the step points "
                f"({v['dense_err']:.1e} vs {v['step_err']:.1e} on y''=-y, rtol 1e-8)"
            )

    # ---- report ---------------------------------------------------------------------------
    np_spss = numpy_run["s_per_sim_s"] if numpy_run else float("nan")
    rows = []
    for name, r in runs.items():
        ref = r["reference"]
        rows.append(
            (
                ("REF  " if ref else "bj   ") + name,
                r["span_s"],
                r["first_call_s"],
                r["warm_s"],
                r["s_per_sim_s"],
                f"{r['steps']}+{r['rejected_steps']}",
                f"{r['rhs_evaluations_counted']} ({r['rhs_evaluations_reported']})",
                r["us_per_rhs"],
                "(ref)" if ref else r["spectrum_err_db"],
                "(ref)" if ref else r["time_err_rel_ptp"],
                np_spss / r["s_per_sim_s"],
            )
        )
    if numpy_run:
        rows.append(
            (
                f"np   scipy RK45 rtol {numpy_run['rtol']:.0e} atol {numpy_run['atol']:.0e}",
                numpy_run["span_s"],
                None,
                numpy_run["wall_s"],
                np_spss,
                f"{numpy_run['accepted_steps']}+~{numpy_run['rejected_steps_est']}",
                f"{numpy_run['nfev']}",
                numpy_run["us_per_rhs"],
                None,
                numpy_run["fz_left_maxdiff_rel_ptp_vs_reference"],
                1.0,
            )
        )
    if single_b:
        rows.append(
            (
                f"bj   {base_name}, single",
                t1_b,
                single_b["first_call_s"],
                single_b["warm_s"],
                single_b["s_per_sim_s"],
                f"{single_b['steps']}+{single_b['rejected_steps']}",
                "",
                None,
                None,
                None,
                np_spss / single_b["s_per_sim_s"],
            )
        )
    for b, r in batch.items():
        rows.append(
            (
                f"bj   vmap batch {b} (random case-1 waviness), per sample",
                t1_b,
                r["first_call_s"],
                r["per_sample_s"],
                r["per_sample_s_per_sim_s"],
                f"mean {r['steps_mean']:.0f}",
                "",
                None,
                None,
                None,
                np_spss / r["per_sample_s_per_sim_s"],
            )
        )
    if grad_run:
        rows.append(
            (
                "bj   loss sum (Fz[0]-mean)^2, forward",
                grad_run["span_s"],
                grad_run["forward_first_s"],
                grad_run["forward_warm_s"],
                grad_run["forward_warm_s"] / grad_run["span_s"],
                "",
                "",
                None,
                None,
                None,
                np_spss / (grad_run["forward_warm_s"] / grad_run["span_s"]),
            )
        )
        rows.append(
            (
                "bj   jax.grad of it wrt 17 amplitudes",
                grad_run["span_s"],
                grad_run["grad_first_s"],
                grad_run["grad_warm_s"],
                grad_run["grad_warm_s"] / grad_run["span_s"],
                "",
                "",
                None,
                None,
                None,
                None,
            )
        )

    def fmt(v, spec):
        return "" if v is None else (v if isinstance(v, str) else format(v, spec))

    head = [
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
    specs = ["", ".4f", ".2f", ".3f", ".2f", "", "", ".1f", ".1f", ".1e", ".1f"]
    cells = [[fmt(v, s) for v, s in zip(row, specs)] for row in rows]
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(head)]
    print()
    print(
        f"Case 1 (Jang & Jeong 2004), transient 0, {sr:g} Hz output, CPU x{os.cpu_count()}; "
        f"warm = best of {args.repeats}; ratio vs baseline = numpy/scipy s-per-sim-s / row's"
    )

    def joined(cs):
        return " | ".join(
            x.ljust(w) if i == 0 else x.rjust(w) for i, (x, w) in enumerate(zip(cs, widths))
        )

    line = joined(head)
    print(line)
    print("-" * len(line))
    for c in cells:
        print(joined(c))
    print(
        f"spec err dB: 20 log10(max|A - A_ref| / max A_ref) of the left axial force spectrum "
        f"(Hann, {1 / args.span:.0f} Hz bins) vs REF; strongest line at {strongest:.0f} Hz. "
        f"-80 dB lines resolved to 10 % where err < -100 dB: "
        + ", ".join(
            f"{n} [{'yes' if r['spectrum_err_db'] < -100 else 'no'}, {r['spectrum_err_db']:.0f} dB]"
            for n, r in runs.items()
            if not r["reference"]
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
        "step points): " + ", ".join(f"{k} {v['ratio']:.3g}" for k, v in dense.items())
    )

    base = runs[base_name]
    targets = {}
    targets[f"one simulated second of case 1 <= {TARGET_S_PER_SIM_S:g} s wall ({base_name})"] = (
        base["s_per_sim_s"],
        base["s_per_sim_s"] <= TARGET_S_PER_SIM_S,
        "s",
    )
    best_name = target_name
    targets[
        f"  ... fastest setting resolving -80 dB lines ({best_name}, spec err "
        f"{runs[best_name]['spectrum_err_db']:.0f} dB)"
    ] = (runs[best_name]["s_per_sim_s"], runs[best_name]["s_per_sim_s"] <= TARGET_S_PER_SIM_S, "s")
    if numpy_target:
        sp_t = numpy_target["s_per_sim_s"] / runs[best_name]["s_per_sim_s"]
        targets[f"  ... {TARGET_NUMPY_SPEEDUP:g}x numpy/scipy at that setting's rtol/atol"] = (
            sp_t,
            sp_t >= TARGET_NUMPY_SPEEDUP,
            "x",
        )
    if untuned:
        targets["  (XLA's default CPU scheduler, subprocess: the gain of bearingjax's)"] = (
            untuned["speedup"],
            None,
            "x",
        )
    if numpy_run:
        sp_ = np_spss / base["s_per_sim_s"]
        targets[f">= {TARGET_NUMPY_SPEEDUP:g}x faster than numpy/scipy (same rtol/atol)"] = (
            sp_,
            sp_ >= TARGET_NUMPY_SPEEDUP,
            "x",
        )
        if label("dopri5", 1e-7, 1e-9) in runs:
            sp5 = np_spss / runs[label("dopri5", 1e-7, 1e-9)]["s_per_sim_s"]
            targets["  ... same method (bj dopri5 vs scipy RK45)"] = (
                sp5,
                sp5 >= TARGET_NUMPY_SPEEDUP,
                "x",
            )
    for b, r in batch.items():
        targets[f"batch {b}: cost per sample <= {TARGET_BATCH_FRACTION:g} x single run"] = (
            r["per_sample_over_single"],
            r["per_sample_over_single"] <= TARGET_BATCH_FRACTION,
            "x",
        )
    if grad_run:
        targets[f"gradient <= {TARGET_GRADIENT_RATIO:g}x forward solve"] = (
            grad_run["grad_over_forward"],
            grad_run["grad_over_forward"] <= TARGET_GRADIENT_RATIO,
            "x",
        )
    summary_table(runs, base_name, numpy_run, single_b, batch, grad_run)
    print()
    print("Targets (issue):")
    for k, (v, ok, unit) in targets.items():
        tag = "    " if ok is None else ("PASS" if ok else "MISS")
        print(f"  {tag}  {k:72s} measured {v:.2f} {unit}")
    print()
    print(
        "Checks: numpy RHS vs bj.vector_field max rel diff "
        f"{rhs_check['max_elementwise_rel']:.1e} "
        f"({'OK' if rhs_check['max_elementwise_rel'] < 1e-8 else 'FAIL'}, < 1e-8 required)"
        + (
            f"; numpy vs bearingjax left F_z over {numpy_run['span_s']:g} s: max diff / p-p "
            f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_baseline']:.1e} (baseline), "
            f"{numpy_run['fz_left_maxdiff_rel_ptp_vs_reference']:.1e} (REF)"
            if numpy_run
            else ""
        )
        + "".join(
            f"; batch {b} member 0 vs single {r['member0_vs_single_max_rel']:.1e}"
            for b, r in batch.items()
        )
        + (f"; gradient vs central FD {grad_run['fd_rel_diff']:.1e}" if grad_run else "")
    )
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

    for r in runs.values():
        r.pop("_res")
    result = {
        "description": "case 1 time simulation: bearingjax solvers, numpy/scipy, vmap, grad; "
        "see the docstring of experiments/benchmark_simulate.py",
        "args": {k: (str(v) if isinstance(v, Path) else v) for k, v in vars(args).items()},
        "bearingjax_runs": runs,
        "numpy_scipy": numpy_run,
        "numpy_scipy_at_target_tolerance": numpy_target,
        "target_setting": target_name,
        "untuned_xla_cpu_scheduler": untuned,
        "xla_cpu_tuning": _config.XLA_CPU_TUNING,
        "rhs_check": rhs_check,
        "dense_output_check": dense,
        "strongest_line_hz": strongest,
        "batch_single": single_b,
        "batch": {str(k): v for k, v in batch.items()},
        "gradient": grad_run,
        "targets": {
            k.strip(" ."): {"measured": v, "pass": None if ok is None else bool(ok), "unit": u}
            for k, (v, ok, u) in targets.items()
        },
        "issues": issues,
        "environment": {
            "jax": jax.__version__,
            "diffrax": diffrax.__version__,
            "equinox": eqx.__version__,
            "numpy": np.__version__,
            "scipy": scipy.__version__,
            "python": sys.version.split()[0],
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "load_average_start": load_start,
            "load_average_end": load_end,
            **git_at_start,
        },
        "total_s": total,
    }
    write_json_atomic(args.out, result)
    print(f"wrote {args.out}")
    return result


if __name__ == "__main__":
    main()
