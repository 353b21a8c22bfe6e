"""The rotor in time (Eqs 21-23): waviness-excited response of a rigid rotor on wavy bearings,
integrated by Diffrax.

At every right-hand-side evaluation, for every bearing: the ball azimuths advance with the
cage speed of the unperturbed operating point, ``psi_j = omega_c0 t + 2 pi (j-1)/Z``; the
waviness (Eqs 1-6) and the rotor displacement give each ball's groove-centre distances (Eqs
9-10); each ball's equilibrium (Eqs 11-20, with its own contact angles, centrifugal force and
gyroscopic moment) is solved by Newton iteration started from a linear prediction about the
operating point; the ball forces give the bearing loads on the rotor (Eqs 21-22), and
``M q'' + (G + C) q' = sum of bearing loads`` (Eq 23 with the gyroscopic term corrected).

Damping. The paper adds "small numerical damping, 10^-5 of the stiffness, to the equations of
translational motion only": ``C = diag(c K_xx, c K_yy, c K_zz, 0, 0)`` with ``c = 1e-5 s``
(:attr:`RotorModel.numerical_damping`), plus an optional physical damping matrix.

State scaling. The solver integrates ``y = (q / s, q' / (s w0))`` with ``s`` = 1 um (1 urad
for tilts) and ``w0 = 2 pi 1 kHz``, so that one scalar absolute tolerance means the same thing
for every component; outputs are in SI.
"""

import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import BallInputs, context_from_bearing, jacobian_correction, solve_balls
from ._bearing import ContactPerturbation, ball_inputs, centred_balls, rotor_load
from ._config import check_float64
from ._custom_types import Array
from ._rotor import Spindle, rotor_stiffness
from ._solvers import get_solver

NEWTON_STEPS_DYNAMIC = 5  # linear guess + corrected Jacobian: 4 reach ~1e-9 N, 5 give margin
# "concat": all balls in one flat batch (per-bearing constants repeated per ball; best for
# vmapped Monte Carlo batches); "grid": (bearings, balls) with broadcast constants (best for
# single runs). Measured in experiments/benchmark_simulate.py.
BATCH_LAYOUT = "concat"
_Q_SCALE = np.array([1e-6, 1e-6, 1e-6, 1e-6, 1e-6])
_W0 = 2 * np.pi * 1e3


class BearingModel(eqx.Module):
    """Precomputed per-bearing data of the dynamic model (see :func:`prepare`)."""

    offset: Array  # preload compression (m)
    cage_speed: Array  # omega_c0 (rad/s)
    spin_speed: Array  # |omega_b0| (rad/s)
    x0: Array  # (2,) ball position at the operating point (m)
    d0: Array  # (4,) (delta_r, delta_z, l_i, l_o) at the operating point
    sens: Array  # (2, 4) dX / d(delta_r, delta_z, l_i, l_o)
    ctx: object  # BallContext (Hertz constants etc., computed once)
    corr: tuple  # Newton-matrix correction (F_c, M_G, kinematics) at the operating point


class RotorModel(eqx.Module):
    """A spindle prepared for time simulation: operating point, stiffness, damping, matrices.

    Build with :func:`prepare`; it is a pytree (``jit``/``vmap``/``grad`` friendly).
    """

    spindle: Spindle
    bearings: tuple
    stiffness: Array  # 5x5 rotor stiffness at the operating point
    damping: Array  # 5x5 total damping matrix C
    numerical_damping: Array  # c of C = c diag(K) on translations (s)
    mass_inv: Array
    gyro: Array

    @property
    def speed(self):
        return self.spindle.speed


def prepare(spindle: Spindle, numerical_damping: float = 1e-5, damping=None) -> RotorModel:
    """Operating point and linearisation of `spindle` for :func:`simulate`.

    **Arguments:**
    - `spindle`: :class:`~bearingjax.Spindle`.
    - `numerical_damping`: ``c`` (s) of the paper's damping ``C = c diag(K)`` on the three
      translations (1e-5 as in the paper; 0 to switch off).
    - `damping`: optional extra 5x5 damping matrix (N s/m, N m s/rad), e.g. physical damping.
    """
    check_float64()
    return _prepare(spindle, jnp.asarray(numerical_damping, float),
                    None if damping is None else jnp.asarray(damping, float))


@eqx.filter_jit
def _prepare(spindle: Spindle, numerical_damping, damping) -> RotorModel:
    """Jitted body of :func:`prepare`."""
    offsets = spindle.axial_offsets()
    wi, wo = spindle.race_speeds
    bms = []
    for b, e in zip(spindle.bearings, offsets):
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        st = centred_balls(b, spindle.speed, e, spindle.rotating, spindle.centrifugal,
                           spindle.gyroscopic)
        inp = ball_inputs(b, jnp.zeros(5), jnp.ones(()), jnp.zeros(()), 0.0, 1.0, e,
                          rotating=spindle.rotating)
        d0 = jnp.stack([inp.delta_r, inp.delta_z, inp.inner_offset, inp.outer_offset])

        def sol(d, b=b, ctx=ctx):
            s_ = solve_balls(BallInputs(d[0], d[1], d[2], d[3]), ctx)
            return jnp.stack([s_.x_r, s_.x_z])

        sens = jax.jacfwd(sol)(d0)
        corr = jacobian_correction(st.x_r, st.x_z, BallInputs(d0[0], d0[1], d0[2], d0[3]), ctx)
        bms.append(BearingModel(
            offset=jnp.asarray(e, float), cage_speed=st.cage_speed, spin_speed=jnp.abs(st.ball_speed),
            x0=jnp.stack([st.x_r, st.x_z]), d0=d0, sens=sens, ctx=ctx, corr=corr,
        ))
    k = rotor_stiffness(spindle, offsets=offsets)
    c = jnp.asarray(numerical_damping, float)
    cmat = jnp.diag(jnp.concatenate([c * jnp.diag(k)[:3], jnp.zeros(2)]))
    if damping is not None:
        cmat = cmat + jnp.asarray(damping, float)
    m = spindle.rotor.mass_matrix
    return RotorModel(
        spindle=spindle, bearings=tuple(bms), stiffness=k, damping=cmat, numerical_damping=c,
        mass_inv=jnp.linalg.inv(m), gyro=spindle.rotor.gyroscopic_matrix(spindle.speed),
    )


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
    inp = ball_inputs(b, q, cos_psi, sin_psi, position, sign, bm.offset, perturbation=pert,
                      rotating=sp.rotating)
    dd = jnp.stack([inp.delta_r, inp.delta_z, inp.inner_offset, inp.outer_offset]) - bm.d0[:, None]
    guess = bm.x0[:, None] + bm.sens @ dd  # linear prediction about the operating point
    return inp, (guess[0], guess[1])


def _concat(trees, sizes):
    """Concatenate per-bearing pytrees of per-ball arrays (scalars are repeated per ball)."""

    def cat(*xs):
        return jnp.concatenate(
            [jnp.broadcast_to(x, (n,)) if jnp.ndim(x) == 0 else x for x, n in zip(xs, sizes)]
        )

    return jax.tree_util.tree_map(cat, *trees)


def bearing_loads_at(model: RotorModel, t, q, wavinesses):
    """Loads ``(bearings, 5)`` on the rotor at time `t` and displacement `q`, and a flag that is
    True when every ball's equilibrium converged.

    All balls of all bearings are solved as one batch (one set of array operations over, e.g.,
    32 balls: XLA's per-kernel cost dominates at these sizes), by Newton iteration from a linear
    prediction about the operating point with the analytic contact Jacobian plus a constant
    correction (``jacobian="corrected"``), ``NEWTON_STEPS_DYNAMIC`` steps; derivatives are the
    implicit ones.
    """
    sp = model.spindle
    nb = len(sp.bearings)
    signs = [jnp.asarray(x, float) for x in sp.contact_signs]
    inps, guesses, azim = [], [], []
    for k in range(nb):
        b, bm = sp.bearings[k], model.bearings[k]
        psi, c, s = _azimuths(bm, b.n_balls, t)
        w = None if wavinesses is None else wavinesses[k]
        pert = _perturbation(model, k, t, psi, w)
        inp, guess = _inputs_and_guess(b, bm, sp.positions[k], signs[k], q, c, s, pert, sp)
        inps.append(inp)
        guesses.append(guess)
        azim.append((c, s))
    sizes = [b.n_balls for b in sp.bearings]
    ctxs = [bm.ctx for bm in model.bearings]
    struct = jax.tree_util.tree_structure(ctxs[0])
    if (BATCH_LAYOUT == "grid" and len(set(sizes)) == 1
            and all(jax.tree_util.tree_structure(x) == struct for x in ctxs)):
        # Layout (bearings, balls); per-bearing constants of shape (bearings, 1) broadcast:
        # 10-25 % faster single runs, but vmapped batches gain less (benchmark_simulate.py).
        stack = lambda *xs: jnp.stack(xs)  # noqa: E731
        col = lambda *xs: jnp.stack(xs)[:, None]  # noqa: E731
        balls_all = solve_balls(
            jax.tree_util.tree_map(stack, *inps), jax.tree_util.tree_map(col, *ctxs),
            NEWTON_STEPS_DYNAMIC, guess=jax.tree_util.tree_map(stack, *guesses),
            jacobian="corrected",
            correction=jax.tree_util.tree_map(col, *[bm.corr for bm in model.bearings]),
        )
        balls = [jax.tree_util.tree_map(lambda x, k=k: x[k], balls_all) for k in range(nb)]
    elif all(jax.tree_util.tree_structure(x) == struct for x in ctxs):
        balls_all = solve_balls(
            _concat(inps, sizes), _concat(ctxs, sizes), NEWTON_STEPS_DYNAMIC,
            guess=_concat(guesses, sizes), jacobian="corrected",
            correction=_concat([bm.corr for bm in model.bearings], sizes),
        )
        edges = np.cumsum([0] + sizes)
        balls = [jax.tree_util.tree_map(lambda x, a=a, e=e: x[a:e], balls_all)
                 for a, e in zip(edges[:-1], edges[1:])]
    else:
        balls = [solve_balls(inps[k], ctxs[k], NEWTON_STEPS_DYNAMIC, guess=guesses[k],
                             jacobian="corrected", correction=model.bearings[k].corr)
                 for k in range(nb)]
    loads = [rotor_load(sp.bearings[k], balls[k], azim[k][0], azim[k][1], sp.positions[k],
                        signs[k], model.bearings[k].offset, sp.rotating) for k in range(nb)]
    ok = jnp.all(jnp.stack([jnp.all(bl.converged) for bl in balls]))
    return jnp.stack(loads), ok


def _scales():
    s = jnp.asarray(_Q_SCALE)
    return s, s * _W0


def vector_field(t, y, args):
    """Diffrax vector field of the scaled state (see the module docstring)."""
    model, wavinesses = args
    sq, sv = _scales()
    q, v = y[:5] * sq, y[5:] * sv
    loads, ok = bearing_loads_at(model, t, q, wavinesses)
    force = loads.sum(axis=0) - (model.gyro + model.damping) @ v
    acc = model.mass_inv @ force
    dy = jnp.concatenate([v / sq, acc / sv])
    # A ball solve that did not converge makes the step fail (NaN -> rejected step).
    return jnp.where(ok, dy, jnp.nan)


class SimulationResult(eqx.Module):
    """A time simulation: uniform samples after the transient was discarded (SI units).

    - `ts`: times (s), shape ``(n,)``; `dt`: sample interval (s).
    - `q`, `qdot`: rotor displacement ``(x, y, z, theta_x, theta_y)`` and its rate, ``(n, 5)``.
    - `loads`: per bearing ``(F_x, F_y, F_z, M_x, M_y)`` on the rotor, ``(n, bearings, 5)``.
    - `model`: the :class:`RotorModel` (operating point) it was run at.
    - `steps`, `rejected_steps`: integrator statistics; `rhs_evaluations`: vector-field calls
      (stages x steps + one per output sample); `success`: False if the solve failed.
    """

    ts: Array
    q: Array
    qdot: Array
    loads: Array
    model: RotorModel
    steps: Array
    rejected_steps: Array
    rhs_evaluations: Array
    success: Array

    @property
    def dt(self):
        return self.ts[1] - self.ts[0]

    def radial_force(self, bearing: int) -> Array:
        """``(F_x, F_y)`` of one bearing, ``(n, 2)`` (N)."""
        return self.loads[:, bearing, :2]

    def axial_force(self, bearing: int) -> Array:
        return self.loads[:, bearing, 2]

    def moment(self, bearing: int) -> Array:
        """``(M_x, M_y)`` (N m)."""
        return self.loads[:, bearing, 3:]

    def channels(self) -> dict:
        """Named signals (1-D arrays) for spectra: rotor displacements and per-bearing loads."""
        out = {"x": self.q[:, 0], "y": self.q[:, 1], "z": self.q[:, 2],
               "theta_x": self.q[:, 3], "theta_y": self.q[:, 4]}
        for k in range(self.loads.shape[1]):
            for i, n in enumerate(["Fx", "Fy", "Fz", "Mx", "My"]):
                out[f"{n}[{k}]"] = self.loads[:, k, i]
        return out


def default_max_steps(duration: float, model_speed_hint=None) -> int:
    """Steps budget for a span: a mean step of 0.5 us (the stiff axial mode needs ~ 3-10 us
    at rtol 1e-8), so long runs do not fail with Diffrax's default of 4096."""
    return int(math.ceil(duration / 0.5e-6)) + 1000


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
    throw: bool = True,
) -> SimulationResult:
    """Simulate the rotor excited by bearing waviness (Eqs 1-23), by Diffrax.

    **Arguments:**
    - `model`: a :class:`RotorModel` from :func:`prepare` (or a :class:`Spindle`, prepared with
      the defaults).
    - `waviness`: tuple with one :class:`~bearingjax.Waviness` (or None) per bearing; None for
      perfect bearings.
    - `duration`: simulated time kept for output (s); the frequency resolution of a spectrum of
      it is ``1/duration`` Hz.
    - `transient`: simulated time before that, discarded (s).
    - `sample_rate`: output sampling rate (Hz); outputs come from the solver's dense output
      (``SaveAt(ts=...)``), no linear interpolation.
    - `solver`: ``"dopri8"`` (default: the cheapest per simulated second at these tolerances,
      see ``experiments/benchmark_simulate.py``), ``"tsit5"``, ``"dopri5"``, ``"rkf45"`` (the
      paper's) or a Diffrax solver.
    - `rtol`, `atol`: tolerances of the PID step-size controller (`atol` on the scaled state,
      1 unit = 1 um or 1 urad; 1 unit/ms for rates).
    - `y0`: initial ``(q, qdot)`` (SI, shape ``(10,)``); default the static preloaded equilibrium
      (the centred rotor, where the bearing loads balance).
    - `max_steps`: default from the span (:func:`default_max_steps`).
    - `adjoint`: Diffrax adjoint for gradients (default
      ``RecursiveCheckpointAdjoint(checkpoints=...)`` with one checkpoint per ~16 steps).
    - `throw`: raise if the solve fails (set False under ``vmap`` to get the result code).

    **Returns:** :class:`SimulationResult`.

    Differentiable (``jax.grad``) with respect to waviness amplitudes/phases, geometry, speed;
    ``jit``- and ``vmap``-able; the ball equilibria are differentiated implicitly.
    """
    check_float64()
    if not isinstance(model, RotorModel):
        model = prepare(model)
    if duration <= 0 or transient < 0 or sample_rate <= 0:
        raise ValueError(
            f"duration ({duration}) and sample_rate ({sample_rate}) must be > 0, transient "
            f"({transient}) >= 0"
        )
    n = int(round(duration * sample_rate))
    if n < 4:
        raise ValueError(f"duration x sample_rate = {n} samples; need at least 4")
    t1 = transient + n / sample_rate
    max_steps = default_max_steps(t1) if max_steps is None else int(max_steps)
    if adjoint is None:
        adjoint = diffrax.RecursiveCheckpointAdjoint(checkpoints=max(max_steps // 16, 16))
    return _simulate(model, waviness, float(transient), float(sample_rate), n, solver,
                     float(rtol), float(atol), y0, max_steps, adjoint, float(dt0), throw)


@eqx.filter_jit
def _simulate_impl(model, waviness, ts, t1, solver, rtol, atol, y0, max_steps, adjoint, dt0):
    sq, sv = _scales()
    if y0 is None:
        y0s = jnp.zeros(10)
    else:
        y0 = jnp.asarray(y0, float)
        y0s = jnp.concatenate([y0[:5] / sq, y0[5:] / sv])

    def save(t, y, args):
        q, v = y[:5] * sq, y[5:] * sv
        loads, _ = bearing_loads_at(model, t, q, waviness)
        return q, v, loads

    sol = diffrax.diffeqsolve(
        diffrax.ODETerm(vector_field),
        get_solver(solver),
        t0=0.0,
        t1=t1,
        dt0=dt0,
        y0=y0s,
        args=(model, waviness),
        saveat=diffrax.SaveAt(ts=ts, fn=save),
        stepsize_controller=diffrax.PIDController(rtol=rtol, atol=atol),
        max_steps=max_steps,
        adjoint=adjoint,
        throw=False,
    )
    q, v, loads = sol.ys
    st = sol.stats
    return SimulationResult(
        ts=ts, q=q, qdot=v, loads=loads, model=model, steps=st["num_accepted_steps"],
        rejected_steps=st["num_rejected_steps"],
        rhs_evaluations=st["num_steps"] * _stages(solver) + ts.shape[0],
        success=sol.result == diffrax.RESULTS.successful,
    )


def _stages(solver) -> int:
    s = get_solver(solver)
    # New vector-field evaluations per step attempt (FSAL schemes reuse their last stage).
    return {"Dopri8": 13}.get(type(s).__name__, 6)


def _simulate(model, waviness, transient, sample_rate, n, solver, rtol, atol, y0, max_steps,
              adjoint, dt0, throw):
    ts = transient + jnp.arange(n, dtype=float) / sample_rate
    t1 = ts[-1]
    res = _simulate_impl(model, waviness, ts, t1, solver, rtol, atol, y0, max_steps, adjoint, dt0)
    if throw and isinstance(res.success, jax.core.Tracer):
        # Under an outer jit/vmap: a runtime error through equinox (or pass throw=False and
        # read `success`).
        q = eqx.error_if(res.q, ~jnp.all(res.success),
                         "simulate: the time integration failed (max_steps reached or a ball "
                         "equilibrium failed); pass a larger max_steps or throw=False")
        return eqx.tree_at(lambda r: r.q, res, q)
    if throw:
        ok = np.asarray(res.success)
        if not bool(np.all(ok)):
            raise RuntimeError(
                f"simulate: the time integration failed after {np.max(res.steps)} steps. "
                f"If steps reached max_steps={max_steps}, pass a larger max_steps; a failed ball "
                "equilibrium (contact loss, waviness larger than the preload deflection) also "
                "ends here."
            )
    return res
