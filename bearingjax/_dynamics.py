"""The rotor in time (Eqs 21-23): waviness-excited response of a rigid rotor on wavy bearings,
integrated by Diffrax.

At every right-hand-side evaluation, for every bearing: the ball azimuths advance with the
cage speed of the unperturbed operating point, `psi_j = omega_c0 t + 2 pi (j-1)/Z`; the
waviness (Eqs 1-6) and the rotor displacement give each ball's groove-centre distances (Eqs
9-10); each ball's equilibrium (Eqs 11-20, with its own contact angles, centrifugal force and
gyroscopic moment) is solved by Newton iteration started from a linear prediction about the
operating point; the ball forces give the bearing loads on the rotor (Eqs 21-22), and
`M q'' + (G + C) q' = sum of bearing loads` (Eq 23 with the gyroscopic term corrected).

The prepared model ([`bearingjax.RotorModel`][], [`bearingjax.prepare`][], the damping) is in
`_model.py`.

State scaling. The solver integrates `y = (q / s, q' / (s w0))` with `s` = 1 um (1 urad
for tilts) and `w0 = 2 pi 1 kHz`, so that one scalar absolute tolerance means the same thing
for every component; outputs are in SI.
"""

import math
import warnings

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import solve_balls
from ._bearing import ContactPerturbation, ball_inputs, rotor_load
from ._checks import concrete_array, static_real
from ._config import check_float64
from ._housing import housed, housing_arrays, housing_slots, relative_q
from ._loads import external_load, has_external_load

# The prepared model lives in _model.py; re-exported here for the time solve's readers.
from ._model import (  # noqa: E402
    TRACE_COUNTS,
    BearingModel,
    RotorModel,
    _concat,
    prepare,
)
from ._progress import solve_meter
from ._results import RESULTS, code_names, first_failure, is_successful, raise_if_failed
from ._rotor import Spindle
from ._simresult import SimulationResult
from ._solvers import get_solver
from ._waviness import Waviness

_Q_SCALE = np.array([1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
_W0 = 2 * np.pi * 1e3


def _azimuths(bm: BearingModel, z: int, t):
    phi = (2.0 * jnp.pi / z) * jnp.arange(z, dtype=float)
    cage = bm.cage_speed * t
    # Angle addition: two scalar trig calls instead of 2 Z.
    cc, sc = jnp.cos(cage), jnp.sin(cage)
    cp, spp = jnp.cos(phi), jnp.sin(phi)  # constants, folded by XLA
    return cage + phi, cc * cp - sc * spp, sc * cp + cc * spp


def _perturbation(model: RotorModel, k: int, t, psi, waviness):
    sp = model.spindle
    z = sp.bearings[k].n_balls
    wi, wo = sp.race_speeds
    if waviness is None:
        p = ContactPerturbation()
    else:
        p = waviness.perturbation(psi, wi * t, wo * t, model.bearings[k].spin_speed * t)
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x, float), (z,)), p)


def _inputs_and_guess(b, bm, position, sign, q, cos_psi, sin_psi, pert, sp: Spindle):
    inp = ball_inputs(
        b, q, cos_psi, sin_psi, position, sign, bm.offset, perturbation=pert, rotating=sp.rotating
    )
    dd = jnp.stack([inp.delta_r, inp.delta_z, inp.inner_offset, inp.outer_offset]) - bm.d0[:, None]
    # Linear prediction about the operating point; multiply-and-reduce, not a dot (one fused
    # kernel on XLA:CPU instead of a library call).
    guess = bm.x0[:, None] + (bm.sens[:, :, None] * dd[None]).sum(axis=1)
    return inp, (guess[0], guess[1])


def bearing_loads_at(model: RotorModel, t, q, wavinesses):
    """Loads `(bearings, 5)` on the rotor at time `t` and displacement `q`, and a flag that is
    True when every ball's equilibrium converged.

    All balls of all bearings are solved as one batch (one set of array operations over, e.g.,
    32 balls: XLA's per-kernel cost dominates at these sizes), by Newton iteration from a linear
    prediction about the operating point with the analytic contact Jacobian plus a constant
    correction (`jacobian="corrected"`), `model.newton_steps` steps; derivatives are the
    implicit ones.
    """
    loads, ok, _ = _loads_and_contacts(model, t, q, wavinesses)
    return loads, ok


def _loads_and_contacts(model: RotorModel, t, q, wavinesses):
    """[`bearingjax.internal.bearing_loads_at`][] plus the smallest contact load of each bearing's
    balls (N, shape `(bearings,)`; 0 where a ball has lost a contact)."""
    loads, ok, contact, _ = _housed_loads(model, t, q, None, wavinesses)
    return loads, ok, contact


def _bearing_q(model: RotorModel, q, u):
    """Per bearing, the rotor's displacement relative to the bearing's outer ring: `q` where
    the ring is fixed, `q - (u_k, 0, 0)` where it sits in a housing that moves by `u_k`."""
    index = housing_slots(model.spindle)
    if u is None or not index:
        return [q] * len(model.spindle.bearings)
    return [
        q if k not in index else relative_q(q, u[index[k]])
        for k in range(len(model.spindle.bearings))
    ]


def _housed_loads(model: RotorModel, t, q, u, wavinesses):
    """`(loads, ok, contact, housing_forces)`: as `_loads_and_contacts`, with the housings
    displaced by `u` `(h, 3)` (None: at rest), and the force of the balls on each housed
    bearing's outer ring `(h, 3)` (N; shape `(0, 3)` without housings)."""
    sp = model.spindle
    nb = len(sp.bearings)
    signs = [jnp.asarray(x, float) for x in sp.contact_signs]
    qs = _bearing_q(model, q, u)
    inps, guesses, azim = [], [], []
    for k in range(nb):
        b, bm = sp.bearings[k], model.bearings[k]
        psi, c, s = _azimuths(bm, b.n_balls, t)
        w = None if wavinesses is None else wavinesses[k]
        pert = _perturbation(model, k, t, psi, w)
        inp, guess = _inputs_and_guess(b, bm, sp.positions[k], signs[k], qs[k], c, s, pert, sp)
        inps.append(inp)
        guesses.append(guess)
        azim.append((c, s))
    sizes = [b.n_balls for b in sp.bearings]
    ctxs = [bm.ctx for bm in model.bearings]
    steps = model.newton_steps
    struct = jax.tree_util.tree_structure(ctxs[0])
    if (
        model.layout == "grid"
        and len(set(sizes)) == 1
        and all(jax.tree_util.tree_structure(x) == struct for x in ctxs)
    ):
        # Layout (bearings, balls); per-bearing constants of shape (bearings, 1) broadcast:
        # 10-25 % faster single runs, but vmapped batches gain less (benchmark_simulate.py).
        stack = lambda *xs: jnp.stack(xs)  # noqa: E731
        col = lambda *xs: jnp.stack(xs)[:, None]  # noqa: E731
        balls_all = solve_balls(
            jax.tree_util.tree_map(stack, *inps),
            jax.tree_util.tree_map(col, *ctxs),
            steps,
            guess=jax.tree_util.tree_map(stack, *guesses),
            jacobian="corrected",
            correction=jax.tree_util.tree_map(col, *[bm.corr for bm in model.bearings]),
        )
        balls = [jax.tree_util.tree_map(lambda x, k=k: x[k], balls_all) for k in range(nb)]
    elif all(jax.tree_util.tree_structure(x) == struct for x in ctxs):
        ctx_b, corr_b = model.ball_ctx, model.ball_corr
        balls_all = solve_balls(
            _concat(inps, sizes),
            _concat(ctxs, sizes) if ctx_b is None else ctx_b,
            steps,
            guess=_concat(guesses, sizes),
            jacobian="corrected",
            correction=_concat([bm.corr for bm in model.bearings], sizes)
            if corr_b is None
            else corr_b,
        )
        edges = np.cumsum([0] + sizes)
        balls = [
            jax.tree_util.tree_map(lambda x, a=a, e=e: x[a:e], balls_all)
            for a, e in zip(edges[:-1], edges[1:])
        ]
    else:
        balls = [
            solve_balls(
                inps[k],
                ctxs[k],
                steps,
                guess=guesses[k],
                jacobian="corrected",
                correction=model.bearings[k].corr,
            )
            for k in range(nb)
        ]

    def load(k, ring):
        b, (c, s) = sp.bearings[k], azim[k]
        return rotor_load(
            b, balls[k], c, s, sp.positions[k], signs[k], model.bearings[k].offset, ring
        )

    loads = [load(k, sp.rotating) for k in range(nb)]
    ok = jnp.all(jnp.stack([jnp.all(bl.converged) for bl in balls]))
    contact = jnp.stack([jnp.min(jnp.minimum(bl.inner_force, bl.outer_force)) for bl in balls])
    # The balls' force on each housed outer ring: their outer contact forces (and the
    # friction where the outer race controls), rotor_load's "outer" branch.
    on_housings = [load(k, "outer")[:3] for k in housed(sp)]
    fh = jnp.stack(on_housings) if on_housings else jnp.zeros((0, 3))
    return jnp.stack(loads), ok, contact, fh


def _contact_lost_near(model: RotorModel, t, q, wavinesses, u=None):
    """True if a ball has no loaded equilibrium at `t` (or within the next 1e-4 s, with `q`
    (and the housings' `u`) held): a static ball solve from scratch (the operating-point solver,
    no linear prediction), for telling a lost contact from a failed vector-field solve after
    the fact."""
    sp = model.spindle
    qs = _bearing_q(model, q, u)

    def lost_at(t_):
        out = []
        for k, (b, bm) in enumerate(zip(sp.bearings, model.bearings)):
            psi, c, s = _azimuths(bm, b.n_balls, t_)
            w = None if wavinesses is None else wavinesses[k]
            pert = _perturbation(model, k, t_, psi, w)
            inp = ball_inputs(
                b,
                qs[k],
                c,
                s,
                sp.positions[k],
                jnp.asarray(sp.contact_signs[k], float),
                bm.offset,
                perturbation=pert,
                rotating=sp.rotating,
            )
            st = solve_balls(inp, bm.ctx, 30)
            # No loaded equilibrium: the static solve (which converges wherever one exists)
            # fails, or finds a contact open.
            out.append(
                jnp.any(~st.converged | (st.inner_deflection <= 0) | (st.outer_deflection <= 0))
            )
        return jnp.any(jnp.stack(out))

    return jnp.any(jax.vmap(lost_at)(t + jnp.linspace(0.0, 1e-4, 9)))


def _scales():
    s = jnp.asarray(_Q_SCALE)
    return s, s * _W0


def _split(model: RotorModel, y):
    """`(q, u, v, w)` in SI from the scaled state `(q, u, q', u') / (s, s, s w0, s w0)`: rotor
    `q, v` `(5,)`, housings `u, w` `(h, 3)` (None without housings)."""
    sq, sv = _scales()
    h = len(housed(model.spindle))
    n = 5 + 3 * h
    q, v = y[:5] * sq, y[n : n + 5] * sv
    if not h:
        return q, None, v, None
    return q, jnp.reshape(y[5:n], (h, 3)) * sq[0], v, jnp.reshape(y[n + 5 :], (h, 3)) * sv[0]


def _housing_acceleration(model: RotorModel, u, w, fh):
    """`u''` `(h, 3)` of the housings under the balls' force `fh` beyond its static value."""
    m, k, c = housing_arrays(model.spindle)
    return (fh - model.housing_preload - k * u - c * w) / m[:, None]


def vector_field(t, y, args):
    """Diffrax vector field of the scaled state (see the module docstring)."""
    model, wavinesses = args
    sq, sv = _scales()
    q, u, v, w = _split(model, y)
    loads, ok, _, fh = _housed_loads(model, t, q, u, wavinesses)
    # Multiply-and-reduce rather than dots (5x5: a library call each on XLA:CPU).
    force = loads.sum(axis=0) - ((model.gyro + model.damping) * v).sum(axis=1)
    if has_external_load(model.spindle):  # static: a spindle without keeps its program
        force = force + external_load(model.spindle, t)
    acc = (model.mass_inv * force).sum(axis=1)
    if u is None:
        dy = jnp.concatenate([v / sq, acc / sv])
    else:
        ah = _housing_acceleration(model, u, w, fh)
        dy = jnp.concatenate([v / sq, w.ravel() / sq[0], acc / sv, ah.ravel() / sv[0]])
    # A ball solve that did not converge makes the step fail (NaN -> rejected step).
    return jnp.where(ok, dy, jnp.nan)


def housing_reference(model: RotorModel):
    """The balls' force on each housed outer ring at the operating point (the rotor at its
    static displacement, no waviness, cage angle 0), `(h, 3)` (N): what the housings' springs
    carry at rest, from which their motion `u` is measured."""
    q = jnp.zeros(5) if model.static_q is None else model.static_q
    return _housed_loads(model, 0.0, q, None, None)[3]


class AliasingWarning(UserWarning):
    """The sample rate is below twice the frequency of a line the waviness excites."""


def default_max_steps(duration: float, model_speed_hint=None) -> int:
    """Steps budget for a span: a mean step of 0.5 us (the stiff axial mode needs ~ 3-10 us
    at rtol 1e-8), so long runs do not fail with Diffrax's default of 4096."""
    return int(math.ceil(duration / 0.5e-6)) + 1000


# Wall time per simulated second on one core of a 2-core machine (paper case, Dopri8, rtol
# 1e-7; experiments/benchmark_simulate.py), for the long-run estimate.
_SECONDS_PER_SIMULATED_SECOND = 5.0


def _check_waviness(model: RotorModel, waviness):
    """Refuse waviness of the wrong shape or implausible size, by name."""
    nb = len(model.spindle.bearings)
    if waviness is None:
        return None
    if isinstance(waviness, Waviness):
        raise TypeError(
            f"waviness must be a tuple with one Waviness (or None) per bearing ({nb} bearings); "
            "got a single Waviness: pass e.g. (w, None)"
        )
    if not isinstance(waviness, (tuple, list)):
        raise TypeError(f"waviness must be a tuple of Waviness/None, got {type(waviness).__name__}")
    if len(waviness) != nb:
        raise ValueError(
            f"waviness has {len(waviness)} entries but the spindle has {nb} bearings: give one "
            "Waviness (or None) per bearing"
        )
    for k, (w, b) in enumerate(zip(waviness, model.spindle.bearings)):
        if w is None:
            continue
        if not isinstance(w, Waviness):
            raise TypeError(f"waviness[{k}] must be a Waviness or None, got {type(w).__name__}")
        if w.n_balls != b.n_balls:
            raise ValueError(
                f"waviness[{k}] is for {w.n_balls} balls but bearing {k} has {b.n_balls}"
            )
        big_a = concrete_array(b.curvature_centre_distance)
        for name, amps in w.amplitude_arrays().items():
            a = concrete_array(amps)
            if a is None or a.size == 0 or big_a is None:
                continue
            if not np.all(np.isfinite(a)):
                raise ValueError(f"waviness[{k}].{name}: amplitudes contain NaN or inf")
            limit = 0.1 * float(big_a)
            worst = float(np.max(np.sum(np.abs(a), axis=-1))) if a.ndim else abs(float(a))
            if worst >= limit:
                raise ValueError(
                    f"waviness[{k}].{name}: amplitudes sum to {worst:.3g} m, beyond 10 % of the "
                    f"groove-centre distance A = {float(big_a):.3g} m (valid: < {limit:.3g} m); "
                    "amplitudes are in metres (1 um = 1e-6)"
                )
    return tuple(waviness)


def _check_aliasing(model, waviness, sample_rate):
    """Warn when a principal line (Table 3, first harmonic) lies above Nyquist."""
    if waviness is None:
        return
    from ._frequencies import candidate_lines

    try:
        lines = candidate_lines(model, waviness, harmonics=1, sidebands=0).lines
    except (TypeError, jax.errors.ConcretizationTypeError):  # traced model: cannot tell
        return
    forcing = [ln for ln in lines if ln.source not in ("shaft", "rotor")]
    if not forcing:
        return
    top = max(forcing, key=lambda ln: ln.frequency)
    if top.frequency >= 0.5 * sample_rate:
        warnings.warn(
            f"simulate: sample_rate = {sample_rate:g} Hz is below twice the {top.label} line at "
            f"{top.frequency:.1f} Hz ({top.source}); it will alias. Use sample_rate > "
            f"{2 * top.frequency:.0f} Hz.",
            AliasingWarning,
            stacklevel=3,
        )


def simulate(
    model: RotorModel | Spindle,
    waviness=None,
    duration: float = 0.25,
    *,
    transient: float = 0.05,
    sample_rate: float = 20_000.0,
    solver="dopri8",
    rtol: float = 1e-7,
    atol: float = 1e-9,
    y0=None,
    max_steps: int | None = None,
    adjoint=None,
    dt0: float = 1e-7,
    stepsize_controller=None,
    progress: bool = False,
    max_simulated_time: float = 20.0,
    max_output_bytes: float = 2.0e9,
    throw: bool = True,
) -> SimulationResult:
    """Simulate the rotor excited by bearing waviness (Eqs 1-23), by Diffrax.

    **Arguments:**

    - `model`: a [`bearingjax.RotorModel`][] from [`bearingjax.prepare`][] (or a
      [`bearingjax.Spindle`][], prepared with the defaults).
    - `waviness`: tuple with one [`bearingjax.Waviness`][] (or None) per bearing; None for
      perfect bearings.
    - `duration`: simulated time kept for output (s), > 0; the frequency resolution of a
      spectrum of it is `1/duration` Hz.
    - `transient`: simulated time before that, discarded (s), >= 0.
    - `sample_rate`: output sampling rate (Hz); outputs come from the solver's dense output
      (`SaveAt(ts=...)`), no linear interpolation. An [`bearingjax.AliasingWarning`][] names any
      principal line above Nyquist.
    - `solver`: `"dopri8"` (default: the cheapest per simulated second at these tolerances,
      see `experiments/benchmark_simulate.py`), `"tsit5"`, `"dopri5"`, `"rkf45"` (the
      paper's) or a Diffrax solver.
    - `rtol`, `atol`: tolerances of the PID step-size controller, in (0, 1) and > 0 (`atol` on
      the scaled state, 1 unit = 1 um or 1 urad; 1 unit/ms for rates).
    - `y0`: initial `(q, qdot)` (SI, shape `(10,)`; with `h` housings `(q, u, qdot, udot)`,
      shape `(10 + 6 h,)`, `u` each housing's `(x, y, z)`); default the static preloaded equilibrium
      (the centred rotor, where the bearing loads balance). `"steady"`: the steady state of the
      spectral engine ([`bearingjax.spectral_response`][] `.state_at(0)`), so that no start-up
      transient has to die out (`transient=0` is then enough); where the engine does not apply
      (its result code) an `UserWarning` says so and the static equilibrium is used (under
      `jit`/`vmap`, silently: e.g. `monte_carlo(..., simulate_options={"y0": "steady"})`).
    - `max_steps`: default from the span ([`bearingjax.internal.default_max_steps`][]).
    - `adjoint`: Diffrax adjoint for gradients (default
      `RecursiveCheckpointAdjoint(checkpoints=...)` with one checkpoint per ~16 steps).
    - `stepsize_controller`: a Diffrax step-size controller instead of the default
      `PIDController(rtol, atol, dtmin=1e-12)`; e.g. `diffrax.ConstantStepSize()` with `dt0`
      the step, for a discrete map that is smooth in its inputs to every order (adaptive step
      choices are not differentiated, so second derivatives through an adaptive solve are only
      approximate).
    - `progress`: show progress from inside the compiled solve; results are unchanged. On a
      terminal an animated bar (Diffrax's `TqdmProgressMeter` if tqdm is installed, else
      `TextProgressMeter`); otherwise (a log, a notebook's captured stderr) a few plain lines:
      start, every 10 %, end. `BEARINGJAX_NO_PROGRESS=1` turns it off.
    - `max_simulated_time`, `max_output_bytes`: a run longer than this (s of simulated time,
      transient included) or with larger outputs is refused up front with its time and memory
      estimate; raise them to run it anyway.
    - `throw`: raise [`bearingjax.SolverError`][] if the solve fails, with the reason;
      with False the result carries the code in `result` (per sample under `vmap`).

    **Returns:** [`bearingjax.SimulationResult`][].

    Differentiable (`jax.grad`) with respect to waviness amplitudes/phases, geometry, speed;
    `jit`- and `vmap`-able; the ball equilibria are differentiated implicitly. A ball
    solve that fails makes the step fail; the step size then falls below `1e-12` s within
    a few dozen rejected steps and the solve stops with a code, instead of burning max_steps.
    """
    check_float64()
    if not isinstance(model, RotorModel):
        model = prepare(model)
    duration = static_real("duration (s)", duration, low=0.0)
    transient = static_real("transient (s)", transient, low=0.0, low_open=False)
    sample_rate = static_real("sample_rate (Hz)", sample_rate, low=0.0)
    rtol = static_real("rtol", rtol, low=0.0, high=1.0)
    atol = static_real("atol", atol, low=0.0)
    dt0 = static_real("dt0 (s)", dt0, low=0.0)
    n = int(round(duration * sample_rate))
    if n < 4:
        raise ValueError(f"duration x sample_rate = {n} samples; need at least 4")
    t1 = transient + n / sample_rate
    out_bytes = n * (10 + 5 * len(model.spindle.bearings) + 9 * len(housed(model.spindle))) * 8
    if t1 > max_simulated_time or out_bytes > max_output_bytes:
        hours = t1 * _SECONDS_PER_SIMULATED_SECOND / 3600
        raise ValueError(
            f"simulate: {t1:g} s of simulated time with {n} output samples would take about "
            f"{hours:.2g} h and {out_bytes / 1e9:.2g} GB of outputs; the limits are "
            f"max_simulated_time = {max_simulated_time:g} s and max_output_bytes = "
            f"{max_output_bytes:.3g}. Raise them to run it anyway."
        )
    waviness = _check_waviness(model, waviness)
    _check_aliasing(model, waviness, sample_rate)
    if isinstance(y0, str):
        y0 = _steady_start(model, waviness, y0)
    if y0 is not None:
        y0 = jnp.asarray(y0, dtype=float)
        h = len(housed(model.spindle))
        if y0.shape != (10 + 6 * h,):
            raise ValueError(
                f"y0 must have shape (10,) = (q, qdot), got {y0.shape}"
                if not h
                else f"y0 must have shape ({10 + 6 * h},) = (q, u, qdot, udot) with {h} "
                f"housings (u: each housing's x, y, z), got {y0.shape}"
            )
        y0c = concrete_array(y0)
        if y0c is not None and not np.all(np.isfinite(y0c)):
            raise ValueError("y0 contains NaN or inf")
    if max_steps is None:
        max_steps = default_max_steps(t1)
    elif (
        isinstance(max_steps, bool) or not isinstance(max_steps, (int, np.integer)) or max_steps < 1
    ):
        raise ValueError(f"max_steps = {max_steps!r} must be an integer >= 1")
    max_steps = int(max_steps)
    if adjoint is None:
        adjoint = diffrax.RecursiveCheckpointAdjoint(checkpoints=max(max_steps // 16, 16))
    meter = solve_meter(progress, t1)
    if stepsize_controller is None:
        stepsize_controller = diffrax.PIDController(
            rtol=rtol, atol=atol, dtmin=_DT_MIN, force_dtmin=False
        )
    res = _simulate_impl(
        model,
        waviness,
        # a constant, not a traced expression: under an outer jit XLA may evaluate the
        # expression twice with different roundings (t1 = ts[-1] then falls below the last
        # save time: "saveat.ts must lie between t0 and t1", seen with 6000 samples)
        jnp.asarray(transient + np.arange(n, dtype=float) / sample_rate),
        solver,
        stepsize_controller,
        y0,
        max_steps,
        adjoint,
        dt0,
        meter,
    )
    if throw:
        detail = ""
        if not res.result.is_traced():
            detail = f"(after {int(np.max(np.asarray(res.steps)))} steps; max_steps = {max_steps})"
        token = raise_if_failed(res.result, "simulate", token=res.q, detail=detail)
        if res.result.is_traced():
            res = eqx.tree_at(lambda r: r.q, res, token)
    return res


def _steady_start(model, waviness, y0: str):
    """`y0="steady"`: the spectral engine's state at t = 0, or None (with a warning) where the
    engine does not apply."""
    if y0 != "steady":
        raise ValueError(f"y0 must be an array (q, qdot) or 'steady', got {y0!r}")
    from ._spectral import spectral_response  # the engine is built on this module

    try:
        res = spectral_response(model, waviness, throw=False)
    except ValueError as e:  # e.g. fewer than 5 balls
        warnings.warn(f"y0='steady': {e}; starting from the static equilibrium", stacklevel=3)
        return None
    ok = is_successful(res.result)
    if isinstance(ok, jax.core.Tracer):  # under jit/vmap (e.g. a Monte Carlo): select
        start = res.state_at(0.0)
        return jnp.where(ok, start, jnp.zeros_like(start))
    if not bool(ok):
        warnings.warn(
            f"y0='steady': the spectral engine does not apply ({code_names(res.result).item()}); "
            "starting from the static equilibrium",
            stacklevel=3,
        )
        return None
    return res.state_at(0.0)


_DT_MIN = 1e-12  # s; the paper's initial step. Below it a failed ball solve ends the solve.


@eqx.filter_jit
def _simulate_impl(model, waviness, ts, solver, controller, y0, max_steps, adjoint, dt0, meter):
    TRACE_COUNTS["simulate"] += 1
    sq, sv = _scales()
    h = len(housed(model.spindle))
    n = 5 + 3 * h
    if y0 is None and model.static_q is not None:  # the static equilibrium under the loads
        y0s = jnp.concatenate([model.static_q / sq, jnp.zeros(n + 3 * h)])
    elif y0 is None:
        y0s = jnp.zeros(2 * n)
    else:
        y0s = jnp.concatenate([y0[:n] / sq[0], y0[n:] / sv[0]])

    def save(t, y, args):
        q, u, v, w = _split(model, y)
        loads, _, contact, fh = _housed_loads(model, t, q, u, waviness)
        if u is None:
            return q, v, loads, contact, None
        return q, v, loads, contact, (u, w, _housing_acceleration(model, u, w, fh))

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        get_solver(solver),
        t0=0.0,
        t1=ts[-1],
        dt0=dt0,
        y0=y0s,
        args=(model, waviness),
        saveat=diffrax.SaveAt(ts=ts, fn=save),
        stepsize_controller=controller,
        max_steps=max_steps,
        adjoint=adjoint,
        progress_meter=meter,
        throw=False,
    )
    q, v, loads, contact, housing = sol.ys
    housing = (None, None, None) if housing is None else housing
    st = sol.stats
    finite = jnp.isfinite(contact[:, 0])
    min_contact = jnp.min(jnp.where(finite[:, None], contact, jnp.inf), axis=0)
    # A step-size collapse is how a failed ball solve ends the integration (NaN vector field).
    # Tell a lost contact from a failed solve by solving the balls from scratch at the last
    # good sample (or the initial state) and just after it.
    collapsed = sol.result == diffrax.RESULTS.dt_min_reached
    last = jnp.maximum(jnp.sum(finite) - 1, 0)
    any_saved = jnp.any(finite)
    t_last = jnp.where(any_saved, ts[last], 0.0)
    q_last = jnp.where(any_saved, q[last], y0s[:5] * sq)
    u_last = None
    if h:
        u_last = jnp.where(any_saved, housing[0][last], jnp.reshape(y0s[5:n], (h, 3)) * sq[0])
    unloading = jax.lax.cond(
        collapsed,
        lambda: _contact_lost_near(model, t_last, q_last, waviness, u_last),
        lambda: jnp.zeros((), bool),
    )
    result = first_failure(
        (collapsed & unloading & (model.spindle.contact_loss == "refuse"), RESULTS.contact_lost),
        (collapsed, RESULTS.ball_equilibrium_not_converged),
        (sol.result != diffrax.RESULTS.successful, RESULTS.promote(sol.result)),
        (
            jnp.any(min_contact <= 0.0) & (model.spindle.contact_loss == "refuse"),
            RESULTS.contact_lost,
        ),
        # A fixed-step solve cannot reject a failed step: its NaNs end up in the outputs.
        (~jnp.all(jnp.isfinite(loads)), RESULTS.nonfinite_value),
    )
    return SimulationResult(
        ts=ts,
        q=q,
        qdot=v,
        loads=loads,
        min_contact_load=min_contact,
        model=model,
        steps=st["num_accepted_steps"],
        rejected_steps=st["num_rejected_steps"],
        rhs_evaluations=st["num_steps"] * _stages(solver) + ts.shape[0],
        result=result,
        housing_q=housing[0],
        housing_qdot=housing[1],
        housing_qddot=housing[2],
    )


def _stages(solver) -> int:
    s = get_solver(solver)
    # New vector-field evaluations per step attempt (FSAL schemes reuse their last stage).
    return {"Dopri8": 13}.get(type(s).__name__, 6)
