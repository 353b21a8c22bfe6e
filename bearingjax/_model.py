"""The prepared model of the time solve and of the frequency-domain path: a spindle with its
operating point, every bearing's precomputed ball data (cage and spin speeds, the linear
prediction of the ball solve, the Newton correction) and the rotor's matrices (Eq 23), and the
damping that goes with it.

Damping. The paper adds "small numerical damping, 10^-5 of the stiffness, to the equations of
translational motion only": `C = diag(c K_xx, c K_yy, c K_zz, 0, 0)` with `c = 1e-5 s`
(`RotorModel.numerical_damping`), plus an optional physical damping matrix
([`bearingjax.modal_damping`][] builds one from modal damping ratios).
"""

import collections

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._ball import BallInputs, context_from_bearing, jacobian_correction, solve_balls
from ._bearing import ball_inputs, centred_balls
from ._checks import concrete_array, real
from ._config import check_float64
from ._custom_types import Array
from ._loads import has_point_loads
from ._results import RESULTS, is_successful, raise_if_failed
from ._rotor import Spindle, check_spindle, rotor_stiffness

LAYOUTS = ("concat", "grid")
# Times each compiled body was traced, per name: tests assert that calls of one structure with
# other values (waviness amplitudes, damping, preload) reuse the compiled program.
TRACE_COUNTS: collections.Counter = collections.Counter()
# Newton steps per ball solve in the vector field. From the linear prediction the scaled
# residual of case-1 states falls 5e-4 -> 1.5e-6 -> 2e-9 -> 3e-12 (1 um rotor displacements:
# 5e-3 -> 3e-5 -> 1e-7 -> 3e-10); balls whose predicted residual after the last step is above
# 1e-10 continue with the polish tail (_ball._corrected_newton). 3 steps cost ~2 us less per
# RHS than 5 (experiments/benchmark_simulate.py).
NEWTON_STEPS_DYNAMIC = 3


class BearingModel(eqx.Module):
    """Precomputed per-bearing data of the dynamic model (see [`bearingjax.prepare`][])."""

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

    Build with [`bearingjax.prepare`][]; it is a pytree (`jit`/`vmap`/`grad` friendly).
    """

    spindle: Spindle
    bearings: tuple
    stiffness: Array  # 5x5 rotor stiffness at the operating point
    damping: Array  # 5x5 total damping matrix C
    numerical_damping: Array  # c of C = c diag(K) on translations (s)
    mass_inv: Array
    gyro: Array
    result: RESULTS
    # Newton steps per ball solve in the vector field (linear guess + corrected Jacobian, see
    # NEWTON_STEPS_DYNAMIC; the polish tail finishes any ball left above tolerance) and the
    # ball batch layout: "concat", all balls in one flat
    # batch (per-bearing constants repeated per ball; best for vmapped batches), or "grid",
    # (bearings, balls) with broadcast constants (best for single runs); both measured in
    # experiments/benchmark_simulate.py.
    newton_steps: int = eqx.field(static=True, default=NEWTON_STEPS_DYNAMIC)
    layout: str = eqx.field(static=True, default="concat")
    # The "concat" batch's BallContext and Newton correction, built once by prepare: one scalar
    # copy where every bearing's is equal (concrete values; e.g. a matched pair), else the
    # per-ball concatenation. Scalars broadcast inside the fused kernels instead of being read
    # from 32-element copies: 10.0 -> 7.0 us per 32-ball solve (benchmark_equilibrium.py,
    # the PROTO row). None: concatenated at every call (a model built without prepare).
    ball_ctx: object = None
    ball_corr: object = None
    # Static rotor displacement (x, y, z, theta_x, theta_y) (m, rad) under the spindle's point
    # loads, where simulate starts; None without point loads (the centred rotor, q = 0).
    static_q: object = None
    # The balls' force on each housed outer ring at the operating point `(h, 3)` (N): what the
    # housings' springs carry at rest (`bearingjax._housing`); None without housings.
    housing_preload: object = None

    @property
    def speed(self):
        return self.spindle.speed

    @property
    def success(self):
        return is_successful(self.result)


def prepare(
    spindle: Spindle,
    numerical_damping: float = 1e-5,
    damping=None,
    *,
    newton_steps: int = NEWTON_STEPS_DYNAMIC,
    layout: str = "concat",
    throw: bool = True,
) -> RotorModel:
    """Operating point and linearisation of `spindle` for [`bearingjax.simulate`][].

    **Arguments:**

    - `spindle`: [`bearingjax.Spindle`][].
    - `numerical_damping`: `c` (s) of the paper's damping `C = c diag(K)` on the three
      translations (1e-5 as in the paper; 0 to switch off), `>= 0`.
    - `damping`: optional extra 5x5 damping matrix (N s/m, N m s/rad), e.g. physical damping;
      symmetric positive semi-definite. `None` is a zero matrix (one compiled structure).
    - `newton_steps`: Newton steps per ball solve in the vector field (>= 1).
    - `layout`: `"concat"` or `"grid"` ball batch layout (see [`bearingjax.RotorModel`][]).
    - `throw`: raise [`bearingjax.SolverError`][] if the spindle has no equilibrium
      (the preload cannot be carried, a ball loses contact, a ball solve fails); with False
      the model carries the code in `result`.

    **Returns:** [`bearingjax.RotorModel`][].
    """
    check_float64()
    if not isinstance(spindle, Spindle):
        raise TypeError(
            f"prepare: spindle must be a bearingjax.Spindle, got {type(spindle).__name__}"
            + (
                " (build one with Spindle.two_bearing(rotor, bearing, ...))"
                if type(spindle).__name__ == "BallBearing"
                else ""
            )
        )
    c = jnp.asarray(
        real("numerical_damping (s)", numerical_damping, low=0.0, low_open=False), dtype=float
    )
    if damping is None:
        dmat = jnp.zeros((5, 5))
    else:
        dmat = jnp.asarray(damping, dtype=float)
        if dmat.shape != (5, 5):
            raise ValueError(
                f"damping must be a 5x5 matrix over (x, y, z, theta_x, theta_y), got shape "
                f"{dmat.shape}"
            )
        d = concrete_array(dmat)
        if d is not None:
            if not np.all(np.isfinite(d)):
                raise ValueError("damping contains NaN or inf")
            if np.max(np.abs(d - d.T)) > 1e-9 * max(np.max(np.abs(d)), 1e-300):
                raise ValueError("damping must be symmetric")
            if np.min(np.linalg.eigvalsh(0.5 * (d + d.T))) < -1e-9 * np.max(np.abs(d)):
                raise ValueError("damping must be positive semi-definite (it would feed energy in)")
    if (
        isinstance(newton_steps, bool)
        or not isinstance(newton_steps, (int, np.integer))
        or newton_steps < 1
    ):
        raise ValueError(f"newton_steps = {newton_steps!r} must be an integer >= 1")
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    model = _with_ball_batch(_prepare(spindle, c, dmat, int(newton_steps), layout))
    if has_point_loads(spindle.loads):
        from ._static import static_equilibrium  # the time solve's load function

        model = static_equilibrium(model)
    if any(h is not None for h in spindle.housings):
        from ._dynamics import housing_reference  # the time solve's load function

        model = eqx.tree_at(
            lambda m: m.housing_preload,
            model,
            eqx.filter_jit(housing_reference)(model),
            is_leaf=lambda x: x is None,
        )
    if throw:
        token = raise_if_failed(model.result, "prepare", token=model.stiffness)
        if model.result.is_traced():
            model = eqx.tree_at(lambda m: m.stiffness, model, token)
    return model


def _concat(trees, sizes):
    """Concatenate per-bearing pytrees of per-ball arrays (scalars are repeated per ball)."""

    def cat(*xs):
        return jnp.concatenate(
            [jnp.broadcast_to(x, (n,)) if jnp.ndim(x) == 0 else x for x, n in zip(xs, sizes)]
        )

    return jax.tree_util.tree_map(cat, *trees)


def _all_equal(trees) -> bool:
    """True when the pytrees have one structure and equal concrete leaves (False if traced)."""
    struct = jax.tree_util.tree_structure(trees[0])
    if any(jax.tree_util.tree_structure(t) != struct for t in trees):
        return False
    leaves = [[concrete_array(x) for x in jax.tree_util.tree_leaves(t)] for t in trees]
    if any(x is None for ls in leaves for x in ls):
        return False
    return all(np.array_equal(a, b) for ls in leaves[1:] for a, b in zip(leaves[0], ls))


def _with_ball_batch(model: RotorModel) -> RotorModel:
    """Fill `ball_ctx`/`ball_corr` for the "concat" batch (see [`bearingjax.RotorModel`][]; also
    for a "grid" model, which falls back to it when its bearings' ball counts differ)."""
    ctxs = [bm.ctx for bm in model.bearings]
    corrs = [tuple(bm.corr) for bm in model.bearings]
    struct = jax.tree_util.tree_structure(ctxs[0])
    if any(jax.tree_util.tree_structure(x) != struct for x in ctxs):
        return model  # per-bearing solves (_loads_and_contacts' last branch)
    sizes = [b.n_balls for b in model.spindle.bearings]
    ctx = ctxs[0] if _all_equal(ctxs) else _concat(ctxs, sizes)
    corr = corrs[0] if _all_equal(corrs) else _concat(corrs, sizes)
    return eqx.tree_at(
        lambda m: (m.ball_ctx, m.ball_corr), model, (ctx, corr), is_leaf=lambda x: x is None
    )


@eqx.filter_jit
def _prepare(spindle: Spindle, numerical_damping, damping, newton_steps, layout) -> RotorModel:
    """Jitted body of [`bearingjax.prepare`][]."""
    TRACE_COUNTS["prepare"] += 1
    # The one equilibrium judgement shared with operating_point, natural_frequencies, campbell.
    eq = check_spindle(spindle)
    offsets, guesses = eq.offsets, eq.guesses
    wi, wo = spindle.race_speeds
    bms = []
    for k_, (b, e) in enumerate(zip(spindle.bearings, offsets)):
        g = None if guesses is None else guesses[k_]
        ctx = context_from_bearing(b, wi, wo, spindle.centrifugal, spindle.gyroscopic)
        st = centred_balls(
            b, spindle.speed, e, spindle.rotating, spindle.centrifugal, spindle.gyroscopic, guess=g
        )
        inp = ball_inputs(
            b, jnp.zeros(5), jnp.ones(()), jnp.zeros(()), 0.0, 1.0, e, rotating=spindle.rotating
        )
        d0 = jnp.stack([inp.delta_r, inp.delta_z, inp.inner_offset, inp.outer_offset])

        def sol(d, ctx=ctx, g=g):
            s_ = solve_balls(BallInputs(d[0], d[1], d[2], d[3]), ctx, guess=g)
            return jnp.stack([s_.x_r, s_.x_z])

        sens = jax.jacfwd(sol)(d0)
        corr = jacobian_correction(st.x_r, st.x_z, BallInputs(d0[0], d0[1], d0[2], d0[3]), ctx)
        bms.append(
            BearingModel(
                offset=jnp.asarray(e, float),
                cage_speed=st.cage_speed,
                spin_speed=jnp.abs(st.ball_speed),
                x0=jnp.stack([st.x_r, st.x_z]),
                d0=d0,
                sens=sens,
                ctx=ctx,
                corr=corr,
            )
        )
    k = rotor_stiffness(spindle, offsets=offsets, guesses=guesses)
    c = jnp.asarray(numerical_damping, float)
    cmat = jnp.diag(jnp.concatenate([c * jnp.diag(k)[:3], jnp.zeros(2)])) + damping
    m = spindle.rotor.mass_matrix
    return RotorModel(
        spindle=spindle,
        bearings=tuple(bms),
        stiffness=k,
        damping=cmat,
        numerical_damping=c,
        mass_inv=jnp.linalg.inv(m),
        gyro=spindle.rotor.gyroscopic_matrix(spindle.speed),
        result=eq.result,
        newton_steps=newton_steps,
        layout=layout,
    )


def modal_damping(model_or_spindle, zeta=0.02) -> np.ndarray:
    """A 5x5 damping matrix giving modal damping ratio(s) `zeta` to the undamped modes
    `K phi = omega^2 M phi` of the rotor (gyroscopic coupling ignored for the modes):
    `C = M Phi diag(2 zeta_r omega_r) Phi^T M` with `Phi^T M Phi = I`. Symmetric, positive
    semi-definite; pass it as `prepare(spindle, damping=...)`.

    **Arguments:** a [`bearingjax.Spindle`][] or [`bearingjax.RotorModel`][]; `zeta` a scalar or 5
    ratios (ascending natural frequency), each in `[0, 1)`.
    """
    if isinstance(model_or_spindle, RotorModel):
        spindle, k = model_or_spindle.spindle, np.asarray(model_or_spindle.stiffness)
    elif isinstance(model_or_spindle, Spindle):
        spindle, k = model_or_spindle, np.asarray(rotor_stiffness(model_or_spindle))
    else:
        raise TypeError(
            f"modal_damping needs a Spindle or RotorModel, got {type(model_or_spindle).__name__}"
        )
    z = np.broadcast_to(np.asarray(zeta, float), (5,))
    if not np.all(np.isfinite(z)) or np.any(z < 0) or np.any(z >= 1):
        raise ValueError(f"zeta = {zeta!r} must be in [0, 1)")
    m = np.asarray(spindle.rotor.mass_matrix)
    k = 0.5 * (k + k.T)
    l_inv = np.diag(1 / np.sqrt(np.diag(m)))  # M is diagonal
    lam, v = np.linalg.eigh(l_inv @ k @ l_inv)
    phi = l_inv @ v  # Phi^T M Phi = I
    omega = np.sqrt(np.maximum(lam, 0.0))
    c = m @ phi @ np.diag(2 * z * omega) @ phi.T @ m
    return 0.5 * (c + c.T)
