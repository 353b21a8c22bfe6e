"""Benchmark: ball equilibrium of the paper's spindle (2 bearings x 16 balls, Jang & Jeong 2004).

What is timed (all on the CPU, float64):

1. ``bearing_loads(spindle, q, offsets)``: the 32 ball equilibria (Eqs 9-20, ``solve_balls``) and
   the loads on the rotor (Eqs 21-22), for N different rotor states ``q`` inside ONE compiled
   ``jax.lax.scan``, so that Python dispatch is not what is timed. Per solve = total / N.
2. The same with ``jax.grad`` of a random projection of the loads with respect to ``q``.
3. The optimistix reference route (``solve_balls_optimistix``) in the same loop.
4. A plain numpy implementation of the same equations (written out below, following
   ``bearingjax._ball._ball_physics``), vectorised over the 32 balls, Newton with a complex-step
   2x2 Jacobian (exact to round-off), the same initial guess and number of Newton steps as the
   library, in a Python loop over the same N states.
5. PROTOTYPES (labelled "PROTO", not library code): variants of the JAX solve that test the
   speed-up suggestions, each on top of the previous one: (1) the original algorithm (atan2 for
   zeta, cold start, 10 Newton steps, per bearing), (2) zeta's cos/sin algebraically, (3) warm
   start from the centred-rotor equilibrium with a linear predictor and 3 steps, (4) all 32
   balls in one batch, (5) closed-form Hertz Jacobian + constant kinematic correction (chord
   steps, no jvp in the loop), (6) Eq 10 as an affine map Delta_0 + G q (fixes a slow XLA:CPU
   kernel in reverse mode); (L) the library's own solve_balls with only (6) applied. All keep
   the exact implicit-function-theorem derivative; loads come from the contact-angle cos/sin.

Timing is ``timeit.repeat``-style: every route is compiled first (trace+lower and XLA compile
times are reported separately), then the routes are timed in interleaved rounds (one call of each
per round, so that load from other processes hits all routes alike); best and median over rounds.

Run: ``python experiments/benchmark_equilibrium.py [--repeats 9] [--states 1000] [--full]``
Writes ``experiments/out/benchmark_equilibrium.json`` (atomically).
"""

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
import timeit
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import bearingjax as bj
from bearingjax import _ball
from bearingjax._ball import (
    BallInputs,
    context_from_bearing,
    initial_guess,
    solve_balls,
    solve_balls_optimistix,
)
from bearingjax._bearing import ball_inputs, rotor_load
from bearingjax._rotor import ball_azimuths, bearing_loads

TARGET_FORWARD_US = 10.0
TARGET_GRADIENT_RATIO = 3.0
TARGET_NUMPY_SPEEDUP = 30.0
OUT = Path(__file__).resolve().parent / "out" / "benchmark_equilibrium.json"


# ---------------------------------------------------------------------------------------------
# Setup
# ---------------------------------------------------------------------------------------------
def random_states(n, seed=0):
    """Rotor states q = (x, y, z, theta_x, theta_y): 1e-6 m and 1e-5 rad (normal)."""
    rng = np.random.default_rng(seed)
    q = np.concatenate([rng.normal(0.0, 1e-6, (n, 3)), rng.normal(0.0, 1e-5, (n, 2))], axis=1)
    return q


def compile_loop(fn, *args):
    """jit + lower + compile `fn(*args)`; returns (compiled, trace_lower_s, compile_s)."""
    t0 = time.perf_counter()
    lowered = jax.jit(fn).lower(*args)
    t1 = time.perf_counter()
    compiled = lowered.compile()
    t2 = time.perf_counter()
    return compiled, t1 - t0, t2 - t1


def scan_over(body):
    """``qs -> stack([body(q) for q in qs])`` as one ``lax.scan`` (body gets extra args)."""

    def loop(qs, *args):
        def step(carry, q):
            return carry, body(q, *args)

        return jax.lax.scan(step, jnp.zeros(()), qs)[1]

    return loop


# ---------------------------------------------------------------------------------------------
# Mirror of bearing_loads with an exchangeable ball solver (for the optimistix route)
# ---------------------------------------------------------------------------------------------
def loads_with(spindle, q, offsets, solver, affine=False):
    """Same as ``bearing_loads(spindle, q, offsets)[0]`` but with `solver(inp, ctx)`
    (and, with `affine`, the PROTOTYPE affine form of Eq 10, :func:`_inputs_affine`, "bsum")."""
    wi, wo = spindle.race_speeds
    loads = []
    for k, b in enumerate(spindle.bearings):
        c, s = ball_azimuths(b.n_balls, 0.0)
        pos, sign = spindle.positions[k], spindle.contact_signs[k]
        if affine:
            inp = _inputs_affine(b, q, c, s, pos, sign, offsets[k], spindle.rotating, "bsum")
        else:
            inp = ball_inputs(b, q, c, s, pos, sign, offsets[k], rotating=spindle.rotating)
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        balls = solver(inp, ctx)
        loads.append(rotor_load(b, balls, c, s, pos, sign, offsets[k], spindle.rotating))
    return jnp.stack(loads)


# ---------------------------------------------------------------------------------------------
# Plain numpy implementation (reference for speed and agreement)
# ---------------------------------------------------------------------------------------------
class NumpySpindle:
    """Per-ball constants of the whole spindle as float64 numpy arrays of shape (32,).

    Everything that does not depend on q (geometry, Hertz constants, speeds, offsets) is computed
    once here, as a user of a numpy code would; only Eq 10, the Newton solve and Eqs 21-22 run
    per state.
    """

    def __init__(self, spindle, offsets):
        if spindle.rotating != "inner":
            raise NotImplementedError("numpy reference: inner-ring rotation only (the paper)")
        f = lambda x: float(np.asarray(x))  # noqa: E731
        wi, wo = (f(w) for w in spindle.race_speeds)
        cols = {k: [] for k in (
            "cos_psi", "sin_psi", "position", "sign", "dz0", "r_i", "r_o", "l_i", "l_o",
            "d", "k_i", "k_o", "mass", "ip", "a",
        )}
        self.n_balls = []
        for k, b in enumerate(spindle.bearings):
            n = b.n_balls
            self.n_balls.append(n)
            psi = 2.0 * np.pi * np.arange(n) / n
            a = f(b.curvature_centre_distance)
            a0 = f(b.free_contact_angle)
            d = f(b.ball_diameter)
            vals = dict(
                position=f(spindle.positions[k]),
                sign=float(spindle.contact_signs[k]),
                dz0=a * np.sin(a0) + f(offsets[k]),
                r_i=f(b.inner_groove_centre_radius),
                r_o=f(b.outer_groove_centre_radius),
                l_i=f(b.inner_groove_radius) - 0.5 * d,
                l_o=f(b.outer_groove_radius) - 0.5 * d,
                d=d,
                k_i=f(b.inner_hertz_constant),
                k_o=f(b.outer_hertz_constant),
                mass=f(b.ball_mass),
                ip=f(b.ball_polar_inertia),
                a=a,
            )
            cols["cos_psi"].append(np.cos(psi))
            cols["sin_psi"].append(np.sin(psi))
            for key, v in vals.items():
                cols[key].append(np.full(n, v))
        for key, v in cols.items():
            setattr(self, key, np.concatenate(v))
        self.wi, self.wo = wi, wo
        self.centrifugal, self.gyroscopic = spindle.centrifugal, spindle.gyroscopic
        self.force_scale = self.k_i * (0.01 * self.a) ** 1.5
        # Global axial position of each inner groove centre (bearing centred at z_k).
        self.axial = self.position + self.sign * 0.5 * self.dz0
        self.share = 1.0 / (1.0 + (self.k_o / self.k_i) ** (2.0 / 3.0))
        if self.centrifugal:
            wc0 = 0.5 * (wi + wo)
            fc0 = 0.5 * self.mass * 2.0 * self.r_o * wc0**2
            self.delta_o_min = (fc0 / self.k_o) ** (2.0 / 3.0)
        self.splits = np.cumsum(self.n_balls)[:-1]


def _np_pos15(d):
    """max(d, 0)^1.5; works on complex arrays (complex step), the sign taken on the real part."""
    positive = d.real > 0
    safe = np.where(positive, d, 1.0)
    return np.where(positive, safe * np.sqrt(safe), 0.0)


def np_residual(x_r, x_z, dr, dz, p: NumpySpindle):
    """Force balance (Eq 12) at ball centre (x_r, x_z), following ``_ball_physics`` line by line.

    Works on real or complex arrays. ``zeta = atan(y / x)`` equals ``atan2(y, x)`` here because
    ``x = d_m cos(alpha_o) + D > 0``; numpy's arctan accepts complex arguments (complex step).
    Returns (r_r, r_z, f_i, cos_i, sin_i).
    """
    d = p.d
    lo_len = np.sqrt(x_r * x_r + x_z * x_z)
    inv_lo = 1.0 / lo_len
    cos_o, sin_o = x_r * inv_lo, x_z * inv_lo
    delta_o = lo_len - p.l_o
    vr, vz = dr - x_r, dz - x_z
    li_len = np.sqrt(vr * vr + vz * vz)
    inv_li = 1.0 / li_len
    cos_i, sin_i = vr * inv_li, vz * inv_li
    delta_i = li_len - p.l_i
    f_i = p.k_i * _np_pos15(delta_i)  # Eq 13
    f_o = p.k_o * _np_pos15(delta_o)
    dm = 2.0 * (p.r_o + x_r)  # Eq 18
    zeta = np.arctan((dm * sin_o) / (dm * cos_o + d))  # Eq 20, outer-race control
    cz, sz = np.cos(zeta), np.sin(zeta)
    cos_iz = cos_i * cz + sin_i * sz
    cos_oz = cos_o * cz + sin_o * sz
    inner_lever = dm - d * cos_i
    outer_lever = dm + d * cos_o
    ratio = (outer_lever / inner_lever) * (cos_iz / cos_oz)
    wc = (p.wi + p.wo * ratio) / (1.0 + ratio)  # Eq 16
    wb = (p.wo - p.wi) / (d * (cos_iz / inner_lever + cos_oz / outer_lever))  # Eq 17
    fc = 0.5 * p.mass * dm * wc**2 if p.centrifugal else 0.0 * x_r  # Eq 14
    mg = p.ip * wb * wc * sz if p.gyroscopic else 0.0 * x_r  # Eq 15
    friction = 2.0 * mg / d  # lambda_o = 2, lambda_i = 0
    r_z = f_i * sin_i - f_o * sin_o + friction * cos_o
    r_r = f_i * cos_i - f_o * cos_o - friction * sin_o + fc
    return r_r, r_z, f_i, cos_i, sin_i


_CSTEP = 1e-30  # complex-step size in scaled units (u ~ 0.5)


def np_bearing_loads(q, p: NumpySpindle, steps: int):
    """Loads (bearings, 5) on the rotor and the final scaled residual, numpy, one state."""
    x, y, z, tx, ty = q
    c, s = p.cos_psi, p.sin_psi
    # Eq 10 (inner ring on the rotor, no waviness).
    tilt = ty * c - tx * s
    u_r = x * c + y * s + p.axial * tilt
    u_z = z - p.r_i * tilt
    dr = (p.r_i - p.r_o) + u_r
    dz = p.dz0 + p.sign * u_z
    # Initial guess (``_ball.initial_guess``).
    dist = np.sqrt(dr * dr + dz * dz)
    overlap = np.maximum(dist - p.l_i - p.l_o, 0.0)
    delta_o = overlap * p.share
    if p.centrifugal:
        delta_o = np.maximum(delta_o, p.delta_o_min)
    scale = (p.l_o + delta_o) / dist
    a = p.a
    ur, uz = dr * scale / a, dz * scale / a
    inv_fs = 1.0 / p.force_scale
    # Newton in scaled unknowns; one complex evaluation of shape (2, balls) per step gives the
    # residual (real part) and both Jacobian columns (imaginary part / h).
    h = _CSTEP
    pert_r = np.array([[1j * h], [0.0]])
    pert_z = np.array([[0.0], [1j * h]])
    for _ in range(steps):
        r_r, r_z, *_ = np_residual((ur + pert_r) * a, (uz + pert_z) * a, dr, dz, p)
        rr, rz = r_r[0].real * inv_fs, r_z[0].real * inv_fs
        j_rr = r_r[0].imag * (inv_fs / h) + 1e-12
        j_zr = r_z[0].imag * (inv_fs / h)
        j_rz = r_r[1].imag * (inv_fs / h)
        j_zz = r_z[1].imag * (inv_fs / h) + 1e-12
        inv_det = 1.0 / (j_rr * j_zz - j_rz * j_zr)
        ur = ur - (j_zz * rr - j_rz * rz) * inv_det
        uz = uz - (j_rr * rz - j_zr * rr) * inv_det
    r_r, r_z, f_i, cos_i, sin_i = np_residual(ur * a, uz * a, dr, dz, p)
    # Eqs 21-22: load of the balls on the inner ring, i.e. on the rotor.
    fr, fz = -f_i * cos_i, -f_i * sin_i
    fx, fy, fzg = fr * c, fr * s, p.sign * fz
    mx = p.r_i * s * fzg - p.axial * fy
    my = p.axial * fx - p.r_i * c * fzg
    per_ball = np.stack([fx, fy, fzg, mx, my])  # (5, balls)
    loads = np.stack([blk.sum(axis=1) for blk in np.split(per_ball, p.splits, axis=1)])
    resid = np.max(np.abs(r_r) + np.abs(r_z)) * np.max(inv_fs)
    return loads, resid


# ---------------------------------------------------------------------------------------------
# PROTOTYPES (not library code): faster variants of the ball solve, to test suggestions
# ---------------------------------------------------------------------------------------------
def _proto_physics(x_r, x_z, inp, ctx, trig):
    """``_ball._ball_physics`` (same equations); with trig=False, zeta's cos/sin are computed
    algebraically: (cos, sin)(zeta) = (d_m cos_o + D, d_m sin_o) / hypot(...) (no atan2/cos/sin).
    Returns r_r, r_z, f_i, cos_i, sin_i."""
    d = ctx.ball_diameter
    lo_len = jnp.sqrt(x_r**2 + x_z**2)
    inv_lo = 1.0 / lo_len
    cos_o, sin_o = x_r * inv_lo, x_z * inv_lo
    delta_o = lo_len - inp.outer_offset
    vr, vz = inp.delta_r - x_r, inp.delta_z - x_z
    li_len = jnp.sqrt(vr**2 + vz**2)
    inv_li = 1.0 / li_len
    cos_i, sin_i = vr * inv_li, vz * inv_li
    delta_i = li_len - inp.inner_offset
    f_i = ctx.inner_hertz_constant * _ball._pos15(delta_i)
    f_o = ctx.outer_hertz_constant * _ball._pos15(delta_o)
    dm = 2.0 * (ctx.outer_groove_centre_radius + x_r)
    zx, zy = dm * cos_o + d, dm * sin_o
    if trig:
        zeta = jnp.arctan2(zy, zx)
        cz, sz = jnp.cos(zeta), jnp.sin(zeta)
    else:
        inv_h = 1.0 / jnp.sqrt(zx * zx + zy * zy)
        cz, sz = zx * inv_h, zy * inv_h
    cos_iz = cos_i * cz + sin_i * sz
    cos_oz = cos_o * cz + sin_o * sz
    inner_lever = dm - d * cos_i
    outer_lever = dm + d * cos_o
    ratio = (outer_lever / inner_lever) * (cos_iz / cos_oz)
    wc = (ctx.inner_speed + ctx.outer_speed * ratio) / (1.0 + ratio)
    wb = (ctx.outer_speed - ctx.inner_speed) / (d * (cos_iz / inner_lever + cos_oz / outer_lever))
    fc = 0.5 * ctx.ball_mass * dm * wc**2 if ctx.centrifugal else jnp.zeros_like(x_r)
    mg = ctx.ball_polar_inertia * wb * wc * sz if ctx.gyroscopic else jnp.zeros_like(x_r)
    friction = 2.0 * mg / d
    r_z = f_i * sin_i - f_o * sin_o + friction * cos_o
    r_r = f_i * cos_i - f_o * cos_o - friction * sin_o + fc
    return r_r, r_z, f_i, cos_i, sin_i


def _proto_scaled(u_r, u_z, inp, ctx, trig):
    a = ctx.length_scale
    r_r, r_z, *_ = _proto_physics(u_r * a, u_z * a, inp, ctx, trig)
    s = 1.0 / ctx.force_scale
    return r_r * s, r_z * s


def _proto_jacobian(u_r, u_z, inp, ctx, trig):
    one, zero = jnp.ones_like(u_r), jnp.zeros_like(u_r)
    f = lambda ur, uz: _proto_scaled(ur, uz, inp, ctx, trig)  # noqa: E731
    (r_r, r_z), (j_rr, j_zr) = jax.jvp(f, (u_r, u_z), (one, zero))
    _, (j_rz, j_zz) = jax.jvp(f, (u_r, u_z), (zero, one))
    return (r_r, r_z), (j_rr + 1e-12, j_rz, j_zr, j_zz + 1e-12)


def _proto_hertz(x_r, x_z, inp, ctx):
    """Residual of Eq 12 (physical units, no atan2/cos/sin) and the CLOSED-FORM Jacobian of its
    Hertz part only: d/dx (f_i n_i - f_o n_o) = -sum_c [k_c n_c n_c^T + (f_c/l_c)(I - n_c n_c^T)]
    with k_c = 1.5 K_c sqrt(delta_c) (symmetric: j_rz = j_zr). The centrifugal and gyroscopic
    terms' derivatives are left out (they are added as a constant correction by the caller)."""
    d = ctx.ball_diameter
    lo_len = jnp.sqrt(x_r**2 + x_z**2)
    inv_lo = 1.0 / lo_len
    cos_o, sin_o = x_r * inv_lo, x_z * inv_lo
    delta_o = lo_len - inp.outer_offset
    vr, vz = inp.delta_r - x_r, inp.delta_z - x_z
    li_len = jnp.sqrt(vr**2 + vz**2)
    inv_li = 1.0 / li_len
    cos_i, sin_i = vr * inv_li, vz * inv_li
    delta_i = li_len - inp.inner_offset
    pos_i, pos_o = delta_i > 0, delta_o > 0
    sq_i = jnp.sqrt(jnp.where(pos_i, delta_i, 1.0))
    sq_o = jnp.sqrt(jnp.where(pos_o, delta_o, 1.0))
    f_i = jnp.where(pos_i, ctx.inner_hertz_constant * delta_i * sq_i, 0.0)
    f_o = jnp.where(pos_o, ctx.outer_hertz_constant * delta_o * sq_o, 0.0)
    k_i = jnp.where(pos_i, 1.5 * ctx.inner_hertz_constant * sq_i, 0.0)
    k_o = jnp.where(pos_o, 1.5 * ctx.outer_hertz_constant * sq_o, 0.0)
    t_i, t_o = f_i * inv_li, f_o * inv_lo
    dm = 2.0 * (ctx.outer_groove_centre_radius + x_r)
    zx, zy = dm * cos_o + d, dm * sin_o
    inv_h = 1.0 / jnp.sqrt(zx * zx + zy * zy)
    cz, sz = zx * inv_h, zy * inv_h
    cos_iz = cos_i * cz + sin_i * sz
    cos_oz = cos_o * cz + sin_o * sz
    inner_lever = dm - d * cos_i
    outer_lever = dm + d * cos_o
    ratio = (outer_lever / inner_lever) * (cos_iz / cos_oz)
    wc = (ctx.inner_speed + ctx.outer_speed * ratio) / (1.0 + ratio)
    wb = (ctx.outer_speed - ctx.inner_speed) / (d * (cos_iz / inner_lever + cos_oz / outer_lever))
    fc = 0.5 * ctx.ball_mass * dm * wc**2 if ctx.centrifugal else jnp.zeros_like(x_r)
    mg = ctx.ball_polar_inertia * wb * wc * sz if ctx.gyroscopic else jnp.zeros_like(x_r)
    friction = 2.0 * mg / d
    r_z = f_i * sin_i - f_o * sin_o + friction * cos_o
    r_r = f_i * cos_i - f_o * cos_o - friction * sin_o + fc
    a_i, a_o = k_i - t_i, k_o - t_o
    j_rr = -(a_i * cos_i * cos_i + t_i) - (a_o * cos_o * cos_o + t_o)
    j_rz = -(a_i * cos_i * sin_i) - (a_o * cos_o * sin_o)
    j_zz = -(a_i * sin_i * sin_i + t_i) - (a_o * sin_o * sin_o + t_o)
    return (r_r, r_z), (j_rr, j_rz, j_zz)


def make_proto_solver(steps, trig, warm, jac="jvp"):
    """Prototype ball solve: Newton (rolled fori_loop) with an implicit-function-theorem JVP.

    `warm` is None (library initial guess) or ``(x_c, M, delta_c, corr)``: the centred-rotor
    equilibrium of a ball, ``x_c = (x_r, x_z)``, and the first-order predictor
    ``x0 = x_c + M (Delta - Delta_c)`` with ``M = -J_x^-1 J_Delta`` at the centred state (computed
    once per operating point).

    `jac`: "jvp" (exact Jacobian by two forward-mode passes, as the library: quadratic
    convergence) or "hertz" (closed-form Hertz Jacobian + the constant correction `corr` = exact
    minus Hertz Jacobian at the centred state: a chord method, linear convergence by a factor of
    ~500 per step here, at a fraction of the cost per step). The derivative is always the exact
    implicit-function-theorem one.
    """

    def x0_of(inp, ctx):
        if warm is None:
            return initial_guess(inp, ctx)
        (xc_r, xc_z), m, (dc_r, dc_z), _ = warm
        ddr, ddz = inp.delta_r - dc_r, inp.delta_z - dc_z
        return xc_r + m[0, 0] * ddr + m[0, 1] * ddz, xc_z + m[1, 0] * ddr + m[1, 1] * ddz

    def newton(inp, ctx):
        a = ctx.length_scale
        x_r, x_z = x0_of(jax.lax.stop_gradient(inp), ctx)
        if jac == "hertz":
            c_rr, c_rz, c_zr, c_zz = warm[3]
            eps = 1e-12 * ctx.force_scale / a

            def chord(_, x):
                (r_r, r_z), (j_rr, j_rz, j_zz) = _proto_hertz(x[0], x[1], inp, ctx)
                j = (j_rr + c_rr + eps, j_rz + c_rz, j_rz + c_zr, j_zz + c_zz + eps)
                d_r, d_z = _ball._solve2(j, r_r, r_z)
                return x[0] - d_r, x[1] - d_z

            x_r, x_z = jax.lax.fori_loop(0, steps, chord, (x_r, x_z))
            return x_r / a, x_z / a

        def step(_, u):
            (r_r, r_z), j = _proto_jacobian(u[0], u[1], inp, ctx, trig)
            d_r, d_z = _ball._solve2(j, r_r, r_z)
            return u[0] - d_r, u[1] - d_z

        return jax.lax.fori_loop(0, steps, step, (x_r / a, x_z / a))

    # eqx.filter_custom_jvp (as the library): symbolic-zero tangents (e.g. of ctx) are None and
    # cost nothing; jax.custom_jvp would materialise them as zeros.
    @eqx.filter_custom_jvp
    def solve_scaled(inp, ctx):
        return newton(inp, ctx)

    @solve_scaled.def_jvp
    def solve_scaled_jvp(primals, tangents):
        inp, ctx = primals
        t_inp, t_ctx = tangents
        u_r, u_z = solve_scaled(inp, ctx)
        _, j = _proto_jacobian(u_r, u_z, inp, ctx, trig)
        _, (dr_r, dr_z) = eqx.filter_jvp(
            lambda i, c: _proto_scaled(u_r, u_z, i, c, trig), (inp, ctx), (t_inp, t_ctx)
        )
        du_r, du_z = _ball._solve2(j, dr_r, dr_z)
        return (u_r, u_z), (-du_r, -du_z)

    def solve(inp, ctx):
        """Returns (f_i, cos_i, sin_i, max scaled residual)."""
        u_r, u_z = solve_scaled(inp, ctx)
        a = ctx.length_scale
        r_r, r_z, f_i, cos_i, sin_i = _proto_physics(u_r * a, u_z * a, inp, ctx, trig)
        resid = jnp.max(jnp.abs(r_r) + jnp.abs(r_z)) / ctx.force_scale
        return f_i, cos_i, sin_i, jax.lax.stop_gradient(resid)

    return solve


def _same_bearing(a, b):
    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    return ta == tb and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def warm_start_data(spindle, offsets, k):
    """Centred-rotor equilibrium of bearing k and the 2x2 predictor (all balls alike at q=0)."""
    b = spindle.bearings[k]
    wi, wo = spindle.race_speeds
    ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
    one = jnp.ones(())
    inp_c = ball_inputs(b, jnp.zeros(5), one, 0.0 * one, spindle.positions[k],
                        spindle.contact_signs[k], offsets[k], rotating=spindle.rotating)
    st = solve_balls(inp_c, ctx)
    xc = jnp.stack([st.x_r, st.x_z])

    def resid(x, dd):
        i = BallInputs(dd[0], dd[1], inp_c.inner_offset, inp_c.outer_offset)
        return jnp.stack(_proto_physics(x[0], x[1], i, ctx, False)[:2])

    dc = jnp.stack([inp_c.delta_r, inp_c.delta_z])
    jx = jax.jacfwd(resid, argnums=0)(xc, dc)
    jd = jax.jacfwd(resid, argnums=1)(xc, dc)
    m = -jnp.linalg.solve(jx, jd)
    _, (h_rr, h_rz, h_zz) = _proto_hertz(st.x_r, st.x_z, inp_c, ctx)
    corr = (jx[0, 0] - h_rr, jx[0, 1] - h_rz, jx[1, 0] - h_rz, jx[1, 1] - h_zz)
    return (st.x_r, st.x_z), m, (inp_c.delta_r, inp_c.delta_z), corr


def _inputs_affine(b, q, c, s, pos, sign, off, rotating, form="dot"):
    """``ball_inputs`` written as ``Delta = Delta_0 + G q`` (Eq 10 is affine in q): G (balls, 5)
    by jacfwd at q = 0 (loop-invariant, hoisted by XLA). In reverse mode the library's
    ``q[0], ..., q[4]`` scalars transpose into pads of per-ball reductions, which XLA:CPU fuses
    into one kernel of ~1000 ops evaluated per output element (~45 us here); ``G q`` transposes
    into one product. `form`: "dot" (``G @ q``) or "bsum" (``(G * q).sum(-1)``); which one XLA
    fuses better depends on the surrounding code (measured: "bsum" for the library's per-bearing
    solve, "dot" for the merged prototype)."""
    f = lambda q_: ball_inputs(b, q_, c, s, pos, sign, off, rotating=rotating)  # noqa: E731
    q0 = jnp.zeros(5)
    base = f(q0)
    g_r, g_z = jax.jacfwd(lambda q_: (f(q_).delta_r, f(q_).delta_z))(q0)
    if form == "dot":
        d_r, d_z = g_r @ q, g_z @ q
    else:
        d_r, d_z = (g_r * q).sum(-1), (g_z * q).sum(-1)
    return BallInputs(base.delta_r + d_r, base.delta_z + d_z, base.inner_offset,
                      base.outer_offset)


def proto_loads(spindle, q, offsets, solver, merge, warms, affine=False):
    """Loads (bearings, 5) on the rotor with a prototype ball solver.

    merge=True: all balls of all bearings in one batch (one Newton loop; needs bearings with
    identical constants, true for the paper's spindle). Loads from cos/sin of the contact
    angles directly (no arctan2 -> cos/sin round trip as in BallState/rotor_load).
    """
    wi, wo = spindle.race_speeds
    n = len(spindle.bearings)
    per = []
    for k, b in enumerate(spindle.bearings):
        c, s = ball_azimuths(b.n_balls, 0.0)
        pos, sign = spindle.positions[k], spindle.contact_signs[k]
        if affine:
            inp = _inputs_affine(b, q, c, s, pos, sign, offsets[k], spindle.rotating)
        else:
            inp = ball_inputs(b, q, c, s, pos, sign, offsets[k], rotating=spindle.rotating)
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        per.append((b, c, s, pos, sign, offsets[k], inp, ctx))
    if merge:
        inp = jax.tree_util.tree_map(lambda *x: jnp.concatenate(x), *[p[6] for p in per])
        f_i, cos_i, sin_i, resid = solver(warms[0])(inp, per[0][7])
        sizes = np.cumsum([b.n_balls for b in spindle.bearings])[:-1]
        parts = list(zip(jnp.split(f_i, sizes), jnp.split(cos_i, sizes), jnp.split(sin_i, sizes)))
    else:
        parts, res = [], []
        for k in range(n):
            f_i, cos_i, sin_i, r = solver(warms[k])(per[k][6], per[k][7])
            parts.append((f_i, cos_i, sin_i))
            res.append(r)
        resid = jnp.max(jnp.stack(res))
    loads = []
    for (b, c, s, pos, sign, off, _, _), (f_i, ci, si) in zip(per, parts):
        dz0 = b.curvature_centre_distance * jnp.sin(b.free_contact_angle) + off
        fr, fz = -f_i * ci, -f_i * si
        rad, ax = b.inner_groove_centre_radius, pos + sign * 0.5 * dz0
        fx, fy, fzg = fr * c, fr * s, sign * fz
        mx = rad * s * fzg - ax * fy
        my = ax * fx - rad * c * fzg
        loads.append(jnp.stack([fx.sum(), fy.sum(), fzg.sum(), mx.sum(), my.sum()]))
    return jnp.stack(loads), resid


# ---------------------------------------------------------------------------------------------
# Main
# ---------------------------------------------------------------------------------------------
def git_state():
    root = Path(__file__).resolve().parents[1]
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True,
                                text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "bearingjax"], cwd=root,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return {"commit": commit, "bearingjax_dirty": bool(dirty)}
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


def rel_diffs(a, b):
    """(max elementwise |a-b|/|b|, max |a-b| / (max |b| of that load component))."""
    a, b = np.asarray(a), np.asarray(b)
    elem = np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300))
    comp_scale = np.max(np.abs(b), axis=0, keepdims=True)
    norm = np.max(np.abs(a - b) / comp_scale)
    return float(elem), float(norm)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--states", type=int, default=1000, help="rotor states per loop")
    ap.add_argument("--repeats", type=int, default=9, help="timing rounds (best and median)")
    ap.add_argument("--numpy-repeats", type=int, default=5, help="timing rounds for numpy")
    ap.add_argument("--no-prototypes", action="store_true")
    ap.add_argument("--full", action="store_true",
                    help="also PROTO 2b and the gradient by jacfwd (forward mode), with its check")
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    load_start = os.getloadavg()[0]
    n = args.states
    bj._config.check_float64()
    print(f"jax {jax.__version__}, {jax.devices()[0].platform}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f}; NEWTON_STEPS={_ball.NEWTON_STEPS}, "
          f"UNROLL={getattr(_ball, 'UNROLL', 'n/a')}", flush=True)

    spindle = bj.presets.jang_jeong_2004()
    n_balls = sum(b.n_balls for b in spindle.bearings)
    t0 = time.perf_counter()
    offsets = jax.jit(lambda s: s.axial_offsets())(spindle)
    offsets = tuple(jax.block_until_ready(offsets))
    t_offsets = time.perf_counter() - t0
    print(f"preload offsets (once, jit): {[float(e) for e in offsets]} m in {t_offsets:.1f} s",
          flush=True)
    qs_np = random_states(n)
    qs = jnp.asarray(qs_np)
    w = jnp.asarray(np.random.default_rng(1).normal(size=(len(spindle.bearings), 5)))

    # ---- JAX routes ---------------------------------------------------------------------
    def fwd(q, sp, offs):
        return bearing_loads(sp, q, offs)[0]

    def grad(q, sp, offs, w):
        return jax.grad(lambda q_: jnp.sum(w * bearing_loads(sp, q_, offs)[0]))(q)

    def grad_fwd(q, sp, offs, w):
        # The same gradient by forward mode: w . jacfwd(loads), 5 tangents in one batch.
        return jnp.einsum("kc,kcj->j", w, jax.jacfwd(lambda q_: bearing_loads(sp, q_, offs)[0])(q))

    def optx_route(q, sp, offs):
        return loads_with(sp, q, offs, solve_balls_optimistix)

    def mirror(q, sp, offs):
        return loads_with(sp, q, offs, solve_balls)

    def overhead(q, sp, offs):
        return q * 2.0

    routes = {}  # name -> dict(fn=compiled, args, trace_s, compile_s)

    def add(name, body, *extra):
        fn, tl, tc = compile_loop(scan_over(body), qs, spindle, offsets, *extra)
        routes[name] = dict(fn=fn, args=(qs, spindle, offsets, *extra), trace_s=tl, compile_s=tc)
        print(f"  compiled {name:58s} trace+lower {tl:5.1f} s, XLA compile {tc:5.1f} s",
              flush=True)

    print("compiling (spindle and offsets are traced arguments, as under eqx.filter_jit):",
          flush=True)
    add("loop overhead (body q -> 2q)", overhead)
    add("bearingjax forward", fwd)
    add("bearingjax gradient", grad, w)
    if args.full:
        add("bearingjax gradient by jacfwd (5 tangents)", grad_fwd, w)
    add("optimistix reference", optx_route)

    proto_names = []
    if not args.no_prototypes:
        warms = [warm_start_data(spindle, offsets, k) for k in range(len(spindle.bearings))]
        cold = [None] * len(spindle.bearings)
        same = all(_same_bearing(b, spindle.bearings[0]) for b in spindle.bearings)
        # name: (steps, trig, warm, merge, jac, affine, also time the gradient, only with --full)
        protos = {
            "PROTO 1: atan2 zeta, cold start, 10 steps, per bearing":
                (_ball.NEWTON_STEPS, True, False, False, "jvp", False, False, False),
            "PROTO 2: algebraic zeta, cold start, 10 steps, per bearing":
                (_ball.NEWTON_STEPS, False, False, False, "jvp", False, False, False),
            "PROTO 2b: atan2 zeta + warm start, 3 steps, per bearing":
                (3, True, True, False, "jvp", False, False, True),
            "PROTO 3: 2 + warm start (predictor), 3 steps":
                (3, False, True, False, "jvp", False, False, False),
            "PROTO 4: 3 + all 32 balls in one batch":
                (3, False, True, True, "jvp", False, True, False),
            "PROTO 5: 4 + closed-form Hertz Jacobian, 4 steps":
                (4, False, True, True, "hertz", False, False, False),
            "PROTO 6: 5 + Eq 10 as affine map Delta0 + G q":
                (4, False, True, True, "hertz", True, True, False),
        }
        for name, (steps, trig, warm, merge, jac, affine, with_grad, full_only) in protos.items():
            if (merge and not same) or (full_only and not args.full):
                continue
            wl = warms if warm else cold

            def solver(wm, steps=steps, trig=trig, jac=jac):
                return make_proto_solver(steps, trig, wm, jac)

            def pbody(q, sp, offs, solver=solver, merge=merge, wl=wl, affine=affine):
                loads, resid = proto_loads(sp, q, offs, solver, merge, wl, affine)
                return jnp.concatenate([loads.reshape(-1), resid[None]])

            add(name, pbody)
            proto_names.append(name)
            if with_grad:
                def pgrad(q, sp, offs, w, solver=solver, merge=merge, wl=wl, affine=affine):
                    return jax.grad(lambda q_: jnp.sum(
                        w * proto_loads(sp, q_, offs, solver, merge, wl, affine)[0]))(q)

                add(name[:8].strip(" :") + " gradient", pgrad, w)
                proto_names.append(name[:8].strip(" :") + " gradient")
        # The library's own solver with only the input map changed (suggestion for _bearing.py).
        name_l = "PROTO L: bearingjax solve_balls + affine Eq 10"

        def lbody(q, sp, offs):
            return jnp.concatenate([loads_with(sp, q, offs, solve_balls, affine=True).reshape(-1),
                                    jnp.zeros(1)])

        def lgrad(q, sp, offs, w):
            return jax.grad(lambda q_: jnp.sum(w * loads_with(sp, q_, offs, solve_balls, True)))(q)

        add(name_l, lbody)
        add("PROTO L gradient", lgrad, w)
        proto_names += [name_l, "PROTO L gradient"]

    # ---- results and agreement ----------------------------------------------------------
    def result_of(name):
        return np.asarray(routes[name]["fn"](*routes[name]["args"]))

    out_fwd = result_of("bearingjax forward")
    out_grad = result_of("bearingjax gradient")
    out_optx = result_of("optimistix reference")
    check = jax.jit(jax.vmap(mirror, in_axes=(0, None, None)))(qs[:8], spindle, offsets)
    mirror_diff = rel_diffs(check, out_fwd[:8])
    agreement = {
        "mirror_of_bearing_loads_vs_bearing_loads": mirror_diff,
        "optimistix_vs_forward": rel_diffs(out_optx, out_fwd),
    }
    if args.full:
        # Gradient check: grad of w.loads == w^T jacfwd(loads) (forward mode, another AD path).
        r = routes["bearingjax gradient by jacfwd (5 tangents)"]
        agreement["gradient_by_jacfwd_vs_gradient"] = rel_diffs(r["fn"](*r["args"]), out_grad)

    # ---- numpy reference ----------------------------------------------------------------
    p = NumpySpindle(spindle, offsets)
    steps = _ball.NEWTON_STEPS
    np_out, np_res = zip(*(np_bearing_loads(q, p, steps) for q in qs_np))
    np_out = np.stack(np_out)
    agreement["numpy_vs_forward"] = rel_diffs(np_out, out_fwd)
    agreement["numpy_max_scaled_residual"] = float(np.max(np_res))
    proto_resid = {}
    if proto_names:
        for name in proto_names:
            if "gradient" in name:
                o = np.asarray(routes[name]["fn"](*routes[name]["args"]))
                agreement[f"{name} vs bearingjax gradient"] = rel_diffs(o, out_grad)
                continue
            o = np.asarray(routes[name]["fn"](*routes[name]["args"]))
            agreement[f"{name} vs forward"] = rel_diffs(o[:, :-1].reshape(out_fwd.shape), out_fwd)
            if not name.startswith("PROTO L"):
                proto_resid[name] = float(np.max(o[:, -1]))

    # ---- timing (interleaved rounds) ----------------------------------------------------
    print(f"timing: {args.repeats} interleaved rounds of {n} states per JAX route, "
          f"{args.numpy_repeats} for numpy ...", flush=True)
    for r in routes.values():
        r["fn"](*r["args"]).block_until_ready()  # warm
        r["times"] = []
    np_times = []

    def run_numpy():
        for q in qs_np:
            np_bearing_loads(q, p, steps)

    for i in range(args.repeats):
        for r in routes.values():
            fn, a = r["fn"], r["args"]
            r["times"].append(timeit.Timer(lambda: fn(*a).block_until_ready()).timeit(number=1))
        if i < args.numpy_repeats:
            np_times.append(timeit.Timer(run_numpy).timeit(number=1))

    us = lambda t: 1e6 * t / n  # noqa: E731
    res = {name: {"best_us": us(min(r["times"])), "median_us": us(float(np.median(r["times"]))),
                  "trace_lower_s": r["trace_s"], "compile_s": r["compile_s"]}
           for name, r in routes.items()}
    res["numpy (Python loop, vectorised over balls)"] = {
        "best_us": us(min(np_times)), "median_us": us(float(np.median(np_times))),
        "trace_lower_s": None, "compile_s": None}
    base = res["bearingjax forward"]["best_us"]
    for v in res.values():
        v["ratio_vs_forward"] = v["best_us"] / base

    # ---- report -------------------------------------------------------------------------
    order = ["bearingjax forward", "bearingjax gradient", "optimistix reference",
             "numpy (Python loop, vectorised over balls)", "loop overhead (body q -> 2q)"]
    order += [k for k in res if k not in order]
    width = max(len(k) for k in order) + 2
    print()
    print(f"Ball equilibrium of the paper's spindle ({len(spindle.bearings)} bearings x "
          f"{spindle.bearings[0].n_balls} balls = {n_balls} balls), {n} rotor states, CPU")
    head = (f"{'route':{width}s}| {'us/solve best':>13s} | {'median':>8s} | "
            f"{'ratio vs fwd':>12s} | {'compile s (trace+XLA)':>21s}")
    print(head)
    print("-" * len(head))
    for k in order:
        v = res[k]
        comp = "" if v["compile_s"] is None else f"{v['trace_lower_s']:.1f} + {v['compile_s']:.1f}"
        print(f"{k:{width}s}| {v['best_us']:13.2f} | {v['median_us']:8.2f} | "
              f"{v['ratio_vs_forward']:12.2f} | {comp:>21s}")
    fwd_us = res["bearingjax forward"]["best_us"]
    g_ratio = res["bearingjax gradient"]["best_us"] / fwd_us
    np_speedup = res["numpy (Python loop, vectorised over balls)"]["best_us"] / fwd_us
    optx_ratio = res["optimistix reference"]["best_us"] / fwd_us
    targets = {
        f"forward solve of all {n_balls} balls < {TARGET_FORWARD_US:g} us":
            (fwd_us, fwd_us < TARGET_FORWARD_US),
        f"gradient < {TARGET_GRADIENT_RATIO:g}x forward":
            (g_ratio, g_ratio < TARGET_GRADIENT_RATIO),
        f"bearingjax >= {TARGET_NUMPY_SPEEDUP:g}x faster than numpy":
            (np_speedup, np_speedup >= TARGET_NUMPY_SPEEDUP),
    }
    print()
    print("Targets (issue):")
    for k, (val, ok) in targets.items():
        print(f"  {'PASS' if ok else 'MISS'}  {k:48s} (measured {val:.2f})")
    print(f"  info  optimistix reference / hand Newton: {optx_ratio:.2f}x")
    proto_targets = {}
    pf_name = "PROTO 6: 5 + Eq 10 as affine map Delta0 + G q"
    if pf_name in res and "PROTO 6 gradient" in res:
        pf, pg = res[pf_name]["best_us"], res["PROTO 6 gradient"]["best_us"]
        npu = res["numpy (Python loop, vectorised over balls)"]["best_us"]
        proto_targets = {"forward_us": pf, "gradient_ratio": pg / pf, "numpy_speedup": npu / pf}
        print(f"  info  PROTOTYPE 6 (not library code): forward {pf:.2f} us "
              f"[{'PASS' if pf < TARGET_FORWARD_US else 'MISS'}], gradient {pg / pf:.2f}x "
              f"[{'PASS' if pg / pf < TARGET_GRADIENT_RATIO else 'MISS'}], "
              f"{npu / pf:.0f}x faster than numpy "
              f"[{'PASS' if npu / pf >= TARGET_NUMPY_SPEEDUP else 'MISS'}]")
    print()
    print(f"Setup: preload offsets {t_offsets:.1f} s (jit, once). Compile (trace+lower / XLA): "
          f"forward {res['bearingjax forward']['trace_lower_s']:.1f} / "
          f"{res['bearingjax forward']['compile_s']:.1f} s, gradient "
          f"{res['bearingjax gradient']['trace_lower_s']:.1f} / "
          f"{res['bearingjax gradient']['compile_s']:.1f} s, optimistix "
          f"{res['optimistix reference']['trace_lower_s']:.1f} / "
          f"{res['optimistix reference']['compile_s']:.1f} s")
    print("Agreement (max elementwise rel. diff, max diff / component scale):")
    for k, v in agreement.items():
        print(f"  {k}: " + (f"{v:.2e}" if isinstance(v, float) else f"{v[0]:.2e}, {v[1]:.2e}"))
    if proto_resid:
        print("Prototype max scaled residual over all states (tolerance 1e-9):")
        for k, v in proto_resid.items():
            print(f"  {k}: {v:.1e}")
    load_end = os.getloadavg()[0]
    print(f"load average at end {load_end:.2f} (other processes share the {os.cpu_count()} CPUs; "
          f"best-of is the estimate, medians show the noise); "
          f"total {time.perf_counter() - t_start:.0f} s")

    result = {
        "description": "per-solve microseconds for all balls of the paper's spindle; see docstring",
        "states": n,
        "repeats": args.repeats,
        "numpy_repeats": args.numpy_repeats,
        "n_balls": n_balls,
        "newton_steps": steps,
        "unroll": getattr(_ball, "UNROLL", None),
        "routes": res,
        "targets": {k: {"measured": v, "pass": bool(ok)} for k, (v, ok) in targets.items()},
        "optimistix_over_hand_newton": optx_ratio,
        "prototype_6_targets": proto_targets,
        "agreement": agreement,
        "prototype_max_scaled_residual": proto_resid,
        "offsets_m": [float(e) for e in offsets],
        "offsets_setup_s": t_offsets,
        "environment": {
            "jax": jax.__version__, "numpy": np.__version__, "python": sys.version.split()[0],
            "platform": platform.platform(), "cpus": os.cpu_count(),
            "load_average_start": load_start, "xla_flags": os.environ.get("XLA_FLAGS"),
            **git_state(),
        },
        "total_s": time.perf_counter() - t_start,
    }
    result["environment"]["load_average_end"] = load_end
    write_json_atomic(OUT, result)
    print(f"wrote {OUT}")
    return result


if __name__ == "__main__":
    main()
