"""The posterior of an identification, sampled by NUTS (BlackJAX, the `posterior` extra).

Where the Gauss-Newton intervals of [`bearingjax.identify`][] rest on a curvature that does not
describe the likelihood (few bins, an unknown near its noise floor, a skewed amplitude, phases
with several modes), [`bearingjax.sample_posterior`][] samples the same likelihood (the fit's
Rice, Gamma or Gaussian band residuals and the nuisances' priors) with the No-U-Turn sampler,
the fit's forward model (the spectral engine or the first-order path) differentiated in
reverse mode at every leapfrog step.

**Priors.** Amplitudes: uniform in the amplitude (so `+ log a` on the sampled log amplitude:
proper toward zero, where a line under the noise leaves the likelihood flat); phases: uniform on
the circle; nuisances: the fit's Gaussian priors on their logarithms.

**The window's correlation between bins.** The likelihood is a product over the band bins,
which the Hann window correlates (adjacent complex bins at -2/3): a composite likelihood, whose
posterior is too narrow or too wide by the ratio of its curvature `H` to the sandwich
`H^-1 V H^-1` that the fit's standard errors use. By default the draws are moved by the
curvature adjustment of Ribatet, Cooley & Davison (2012, Statistica Sinica 22, 813-845):
`theta* = theta_hat + C (theta - theta_hat)` with `C = L_V L_H^T` (`L_H L_H^T = H`,
`L_V L_V^T = H^-1 V H^-1`), which gives the draws the sandwich's covariance near the mode and
keeps the posterior's shape (skew, bounds, several modes) away from it. `adjust=False` returns
the composite posterior as sampled.
"""

import time
from dataclasses import dataclass, field

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._optional import optional_import
from .._results import RESULTS
from .misfit import model_spectra, prior_residuals, residual_parts

# the diagnostics a usable sample passes (Vehtari et al. 2021: split R-hat under 1.01 for a
# final analysis; 1.05 is the usual screen for short chains) and the smallest pooled ESS
RHAT_LIMIT = 1.05
ESS_LIMIT = 100.0
_CHUNK = 100  # sampling steps a compiled call runs between progress lines


def unit_of(kind) -> tuple:
    """The display factor and unit of a parameter of this kind (um, deg, a factor)."""
    return {"amplitude": (1e6, "um"), "phase": (180 / np.pi, "deg")}.get(kind, (1.0, ""))


@dataclass
class Posterior:
    """Result of [`bearingjax.sample_posterior`][].

    - `names`: the sampled parameters (the fitted unknowns' names, then `"nuisance speed"`,
      `"nuisance gain[<channel>]"`, ...); `kinds`: `"amplitude"`, `"phase"` or the nuisance's.
    - `samples`: `(chains, draws, parameters)` in physical units (amplitudes in m, phases in
      rad wrapped to within pi of the fit's, nuisances as factors: the speed's on the model's
      speed), after the curvature adjustment where `adjusted`; `raw`: the sampler's own draws
      (log amplitudes, phases, log factors) before it.
    - `fit_values`, `fit_standard_errors`: the Gauss-Newton estimate and its standard errors.
    - `acceptance` (mean per chain), `divergences` (count), `step_size` (per chain),
      `leapfrogs` (mean integration steps a transition, per chain: its cost in gradients),
      `rhat` (split R-hat per parameter), `ess` (pooled effective sample size per parameter).
    - `result`: [`bearingjax.RESULTS`][] `successful`, or `posterior_not_converged` where an
      R-hat exceeds 1.05, an ESS is under 100 or a transition diverged (`notes` say which).
    """

    names: list
    kinds: list
    samples: np.ndarray
    raw: np.ndarray
    fit_values: np.ndarray
    fit_standard_errors: np.ndarray
    adjusted: bool
    acceptance: np.ndarray
    divergences: int
    step_size: np.ndarray
    leapfrogs: np.ndarray
    rhat: np.ndarray
    ess: np.ndarray
    wall_seconds: float
    result: RESULTS = field(default_factory=lambda: RESULTS.successful)
    notes: list = field(default_factory=list)

    @property
    def converged(self) -> bool:
        return self.result == RESULTS.successful

    def pooled(self) -> np.ndarray:
        """The draws of all chains, `(chains x draws, parameters)`."""
        return self.samples.reshape(-1, self.samples.shape[-1])

    def mean(self) -> np.ndarray:
        return self.pooled().mean(axis=0)

    def std(self) -> np.ndarray:
        return self.pooled().std(axis=0, ddof=1)

    def interval(self, level: float = 0.95) -> np.ndarray:
        """Central posterior intervals, `(parameters, 2)`: the `(1 -+ level) / 2` quantiles."""
        if not 0.0 < level < 1.0:
            raise ValueError(f"level must lie in (0, 1), got {level}")
        q = np.quantile(self.pooled(), [(1 - level) / 2, (1 + level) / 2], axis=0)
        return q.T

    def fit_interval(self, level: float = 0.95) -> np.ndarray:
        """The Gauss-Newton intervals `value -+ z se` beside them, `(parameters, 2)`."""
        from statistics import NormalDist

        z = NormalDist().inv_cdf((1 + level) / 2)
        s = z * self.fit_standard_errors
        return np.stack([self.fit_values - s, self.fit_values + s], axis=1)

    def table(self, level: float = 0.95) -> str:
        iv, gn = self.interval(level), self.fit_interval(level)
        rows = [
            f"{'':45s} {'posterior ' + format(level, '.0%'):>26s} {'Gauss-Newton':>26s}"
            f" {'R-hat':>6s} {'ESS':>6s}"
        ]
        for i, (n, k) in enumerate(zip(self.names, self.kinds)):
            f, unit = unit_of(k)
            rows.append(
                f"{n:45s} {iv[i, 0] * f:11.5f} .. {iv[i, 1] * f:9.5f}  "
                f"{gn[i, 0] * f:11.5f} .. {gn[i, 1] * f:9.5f} {self.rhat[i]:6.3f} "
                f"{self.ess[i]:6.0f} {unit}"
            )
        c, d = self.samples.shape[:2]
        rows.append(
            f"  {c} chains x {d} draws, acceptance {np.mean(self.acceptance):.2f}, "
            f"{self.divergences} divergences, {np.mean(self.leapfrogs):.1f} leapfrogs a "
            f"transition, {self.wall_seconds:.1f} s"
            + (", curvature-adjusted to the sandwich" if self.adjusted else "")
        )
        return "\n".join(rows + [f"  {n}" for n in self.notes])

    def plot(self, level: float = 0.95):
        """Per parameter: the posterior's histogram, its interval, and the Gauss-Newton normal
        density with its interval."""
        from .plots import plot_posterior

        return plot_posterior(self, level)


def _log_density(pb, theta_hat, idx, amplitude, scale):
    """The log posterior in whitened coordinates `z`: the entries `idx` of the fit's
    parameters are `theta_hat[idx] + scale @ z` (`scale scale^T = H^-1`, the fit's inverse
    curvature), the others held at `theta_hat`. Sampling `z` (all scales about 1) keeps Stan's
    mass-matrix regularisation (toward 1e-3 I, absolute) from swamping variances of 1e-9 (a
    fitted speed's log factor): without it, step sizes of 0.03 and 2 % acceptance."""

    def logp(z):
        x = theta_hat[idx] + scale @ z
        theta = theta_hat.at[idx].set(x)
        spectra, ok = model_spectra(theta, pb, None)
        b, _ = residual_parts(spectra, pb)
        lp = -0.5 * (jnp.sum(b**2) + jnp.sum(prior_residuals(pb, theta) ** 2))
        lp = lp + jnp.sum(jnp.where(amplitude, x, 0.0))
        return jnp.where(ok & jnp.isfinite(lp), lp, -jnp.inf)

    return logp


@eqx.filter_jit
def _warmup(pb, theta_hat, idx, amplitude, scale, z0, keys, steps):
    """Stan's window adaptation (step size, dense mass matrix) of every chain (vmapped)."""
    blackjax = optional_import("blackjax", "the NUTS posterior")
    logp = _log_density(pb, theta_hat, idx, amplitude, scale)

    def one(key, x):
        adapt = blackjax.window_adaptation(
            blackjax.nuts,
            logp,
            is_mass_matrix_diagonal=False,
            initial_inverse_mass_matrix=jnp.eye(z0.shape[-1]),
            initial_step_size=0.5,
        )
        (state, params), _ = adapt.run(key, x, num_steps=steps)
        return state, params

    return jax.vmap(one)(keys, z0)


@eqx.filter_jit
def _sample(pb, theta_hat, idx, amplitude, scale, states, params, keys, steps):
    """`steps` NUTS transitions of every chain (vmapped): positions (whitened), acceptance,
    divergence, integration steps."""
    blackjax = optional_import("blackjax", "the NUTS posterior")
    logp = _log_density(pb, theta_hat, idx, amplitude, scale)

    def one(state, p, key):
        kernel = blackjax.nuts(logp, **p)

        def step(s, k):
            s, info = kernel.step(k, s)
            return s, (
                s.position,
                info.acceptance_rate,
                info.is_divergent,
                info.num_integration_steps,
            )

        return jax.lax.scan(step, state, jax.random.split(key, steps))

    return jax.vmap(one)(states, params, keys)


def sample_posterior(
    result,
    *,
    draws: int = 500,
    warmup: int = 300,
    chains: int = 4,
    seed: int = 0,
    adjust: bool = True,
    progress: bool = True,
) -> Posterior:
    """Sample the posterior of an identification by NUTS (needs `pip install
    'bearingjax[posterior]'`, i.e. BlackJAX).

    **Arguments:**

    - `result`: the [`bearingjax.IdentificationResult`][] of a fit by `method="spectral"` or
      `"linear"` under the likelihood misfit (the time solve at every leapfrog step would take
      hours: fit by the spectral engine first). Its identifiable fitted unknowns and nuisances
      are sampled; the others are held at their values.
    - `draws`, `warmup`: transitions per chain kept, and of Stan's window adaptation (step
      size and a dense mass matrix, started from the fit's inverse curvature).
    - `chains`: independent chains (vmapped: one compiled program), started around the fit
      (its inverse curvature's spread): a mode of a phase that the fit's starts did not reach is
      not explored (`identify(starts=...)` searches the phases first), and the curvature
      adjustment is about the fit's mode.
    - `seed`: of the chains' random keys.
    - `adjust`: move the draws by the curvature adjustment to the sandwich (module docs), so
      that the window's correlation between bins is accounted for as in the fit's standard
      errors.
    - `progress`: print the phases and the sampled fraction.

    **Returns:** [`bearingjax.Posterior`][]; its `result` says whether the chains mixed.

    **Raises:** ValueError for a result that has no likelihood to sample (another misfit,
    nothing fitted, the time solve) or bad counts; ImportError naming the extra without
    BlackJAX.
    """
    t0 = time.perf_counter()
    optional_import("blackjax", "the NUTS posterior")
    for name, v, lo in (("draws", draws, 10), ("warmup", warmup, 50), ("chains", chains, 1)):
        if int(v) != v or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    pb = getattr(result, "problem", None)
    if pb is None or result.theta is None:
        raise ValueError(
            "result: holds no fit to sample (nothing was fitted: every unknown "
            "held, or the simulation failed)"
        )
    if result.misfit != "likelihood":
        raise ValueError(
            f"result: misfit {result.misfit!r} is not a likelihood; identify with "
            "misfit='likelihood' (the default where the floor can be estimated)"
        )
    if pb.method not in ("spectral", "linear"):
        raise ValueError(
            f"result: method {pb.method!r}; NUTS evaluates the forward model "
            "thousands of times: identify with method='spectral' (or 'linear')"
        )
    if result.covariance is None:  # every fitted unknown flagged at the optimum
        raise ValueError("result: none of the fitted unknowns is identifiable; nothing to sample")
    cov_all, h_all = np.asarray(result.covariance), np.asarray(result.hessian)
    idx = np.where(np.isfinite(np.diag(cov_all)))[0]
    if idx.size == 0:
        raise ValueError("result: none of the fitted unknowns is identifiable; nothing to sample")
    units = [pb.unknowns[i] for i in idx]
    kinds = [u.kind for u in units]
    names = [
        u.name
        if hasattr(u, "name") and u.kind in ("amplitude", "phase")
        else f"nuisance {u.kind if u.kind != 'gain' else f'gain[{u.channel}]'}"
        for u in units
    ]
    amplitude = jnp.asarray([k == "amplitude" for k in kinds])
    theta_hat = jnp.asarray(result.theta, float)
    x_hat = np.asarray(result.theta, float)[idx]
    cov = cov_all[np.ix_(idx, idx)]
    h = h_all[np.ix_(idx, idx)]
    h_inv = np.linalg.inv(h)
    scale = np.linalg.cholesky(0.5 * (h_inv + h_inv.T))
    key = jax.random.PRNGKey(seed)
    k_init, k_warm, k_draw = jax.random.split(key, 3)
    z0 = jax.random.normal(k_init, (chains, idx.size))  # about the fit, its curvature's spread
    jidx = jnp.asarray(idx)
    if progress:
        print(
            f"  posterior: {chains} chains, {warmup} warm-up and {draws} draws each, "
            f"{idx.size} parameters (the first call compiles)",
            flush=True,
        )
    # BlackJAX's adaptation schedule mixes bool and int arrays: traced under standard promotion
    # (bearingjax's own code holds to strict, the test suite's setting)
    with jax.numpy_dtype_promotion("standard"):
        keys = jax.random.split(k_warm, chains)
        states, params = _warmup(pb, theta_hat, jidx, amplitude, jnp.asarray(scale), z0, keys,
                                 warmup)  # fmt: skip
    pos, acc, div, steps = [], [], [], []
    done = 0
    while done < draws:
        n = min(_CHUNK, draws - done)
        keys = jax.random.split(jax.random.fold_in(k_draw, done), chains)
        with jax.numpy_dtype_promotion("standard"):
            states, (p_, a_, d_, s_) = _sample(pb, theta_hat, jidx, amplitude, jnp.asarray(scale),
                                               states, params, keys, n)  # fmt: skip
        pos.append(np.asarray(p_))
        acc.append(np.asarray(a_))
        div.append(np.asarray(d_))
        steps.append(np.asarray(s_))
        done += n
        if progress:
            print(
                f"  posterior: {done}/{draws} draws, {time.perf_counter() - t0:.1f} s", flush=True
            )
    z, acc, div, steps = (np.concatenate(x, axis=1) for x in (pos, acc, div, steps))
    raw = x_hat + z @ scale.T
    phase = np.array([k == "phase" for k in kinds])
    # phases near the fit's (the likelihood is periodic; a chain may cross a period)
    raw = np.where(phase, x_hat + np.mod(raw - x_hat + np.pi, 2 * np.pi) - np.pi, raw)
    x = raw
    if adjust:
        c = np.linalg.cholesky(0.5 * (cov + cov.T)) @ np.linalg.cholesky(h).T
        x = x_hat + (raw - x_hat) @ c.T
    factor = np.ones(idx.size)
    if "speed" in result.nuisance:  # the sampled speed is relative to the searched one
        factor[kinds.index("speed")] = result.nuisance["speed"]["search"]
    log = np.array([k != "phase" for k in kinds])
    samples = np.where(log, np.exp(x), x) * factor
    fit_values = np.where(log, np.exp(x_hat), x_hat) * factor
    fit_se = np.sqrt(np.diag(cov)) * np.where(log, fit_values, 1.0)
    from blackjax.diagnostics import effective_sample_size, potential_scale_reduction

    if chains > 1:
        rhat = np.asarray(potential_scale_reduction(jnp.asarray(raw)))
    else:
        half = raw.shape[1] // 2  # split R-hat of the one chain's halves
        rhat = np.asarray(
            potential_scale_reduction(
                jnp.asarray(np.stack([raw[0, :half], raw[0, half : 2 * half]]))
            )
        )
    ess = np.asarray(effective_sample_size(jnp.asarray(raw)))
    notes, result_code = [], RESULTS.successful
    for n_, r_, e_ in zip(names, rhat, ess):
        if not r_ < RHAT_LIMIT:
            notes.append(f"{n_}: R-hat {r_:.3f} over {RHAT_LIMIT}: the chains disagree")
        if not e_ > ESS_LIMIT:
            notes.append(f"{n_}: effective sample size {e_:.0f} under {ESS_LIMIT:.0f}")
    if int(div.sum()):
        notes.append(f"{int(div.sum())} divergent transitions: the intervals may be biased")
    if notes:
        result_code = RESULTS.posterior_not_converged
        notes.append("run longer chains (draws=, warmup=) or check the fit")
    return Posterior(
        names=names,
        kinds=kinds,
        samples=samples,
        raw=raw,
        fit_values=fit_values,
        fit_standard_errors=fit_se,
        adjusted=bool(adjust),
        acceptance=acc.mean(axis=1),
        leapfrogs=steps.mean(axis=1),
        divergences=int(div.sum()),
        step_size=np.asarray(params["step_size"]),
        rhat=rhat,
        ess=ess,
        wall_seconds=time.perf_counter() - t0,
        result=result_code,
        notes=notes,
    )


__all__ = ["Posterior", "sample_posterior"]
