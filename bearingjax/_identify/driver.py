"""Identify waviness from measured spectra through the whole differentiable simulation.

The driver: check the arguments and the starting values (refusing implausible ones before
anything is compiled), set aside the unknowns the data cannot inform
(`bearingjax._identify.identifiability`), fit the others (`bearingjax._identify.optimisers` on the
misfit of `bearingjax._identify.misfit`), and assess the optimum (standard errors,
identifiability). Gradients are reverse mode through Diffrax (checkpointed) and the implicit ball
equilibria, Jacobians forward mode; never finite differences.
"""

import dataclasses
import time
from dataclasses import dataclass, field
from functools import partial

import jax.numpy as jnp
import numpy as np

from .._channels import parse_station
from .._model import RotorModel
from .._results import RESULTS, SolverError
from .._waviness import COMPONENTS
from .identifiability import assess, phases_unseen, unseen
from .measured import MeasuredSpectrum
from .misfit import (
    Unknown,
    channel_names,
    forward,
    is_amplitude,
    labelled_lines,
    make_problem,
    set_values,
    template_values,
    to_theta,
    to_values,
)
from .noise import Exclusions, NoiseFloor, estimate_noise
from .nuisance import (
    Nuisance,
    check_nuisance,
    model_at_speed,
    preload_slope,
    relinearised,
    scale_damping,
    scaling_error,
    speed_search,
    split_nuisance,
)
from .optimisers import OPTIMISERS, run

# Starting amplitudes above this (m) are micrometres given as metres: waviness is um-sized.
_AMPLITUDE_LIMIT = 1e-3


@dataclass
class IdentificationResult:
    """Result of [`bearingjax.identify`][].

    - `unknowns`, `values` (physical units: m, rad), `standard_errors` (NaN where not
      identifiable), `identifiable` (bool per unknown) and `notes` (why not). An unknown the
      data cannot inform (its lines outside the band or under the noise floor; a phase in a
      magnitude spectrum) keeps its starting value: it is never fitted.
    - `loss_history` (per iteration, best start), `loss`, `starts` (final loss of every start).
    - `iterations`, `converged`, `message` (of the best start); `evaluations`: calls of the
      compiled loss-and-gradient (or Jacobian) program, each covering all starts.
    - `result`: [`bearingjax.RESULTS`][] code: `successful`,
      `identification_not_converged`, or the failure of the simulation at the start.
    - `measured`, `fitted` ([`bearingjax.MeasuredSpectrum`][] of the model at the optimum; None when
      nothing was simulated), `waviness`.
    - `lines`: `(frequency, label)` of the lines of the unknowns' components (Table 3).
    - `start_values`: final values of every start (starts x fitted unknowns).
    - `method`: `"time"`, `"spectral"` or `"linear"`, how the model spectra were computed.
    - `misfit`: `"likelihood"`, `"log"` or `"linear"`, what was minimised.
    - `noise`: [`bearingjax.NoiseFloor`][] of the measured spectrum (its `sigma(f)` per
      channel, the lines the model lacks that were left out); None where not estimated.
    - `information`: with the likelihood, `{"share": {unknown: {channel: share of its Fisher
      information}}, "snr": {unknown: {channel: its strongest line over the noise sigma}},
      "silent": [channels that carry under 1 % of every unknown's]}`.
    - `check`: for a fit by the spectral engine or the first-order path with `final_check`,
      the time solve at the fitted values: `{"method": "time", "loss": its loss, "fit_loss":
      the fit's own, "difference": {channel: largest |time - fit model| in the bands over the
      strongest band bin}, "spectra": {channel: the time solve's model spectrum}}`; None
      otherwise.
    - `nuisance`: with `nuisance=` ([`bearingjax.Nuisance`][]), per fitted nuisance (`"speed"`,
      `"damping"`, `"gain[<channel>]"`) a dict: `value` (the speed's factor on the model's
      speed, the damping matrix's factor, or the gain), `standard_error`, `prior_sigma`,
      `identifiable`, `informed` (its standard error is under 0.9 of its prior's: the data,
      not the prior, fixed it); for the speed also `speed_rpm`, `search` (the factor the
      search found, before the fit; its trials and scores in `search_factors`,
      `search_scores`) and
      `scaling_error` (the kinematic scaling's own error at the fitted speed: the largest
      change of a first-order line, over its channel's strongest, against the model prepared
      at that speed).
    - `problem`, `theta`, `hessian`, `covariance`: the fit's problem, its optimum (log amplitudes
      and factors, radians), information and sandwich there ([`bearingjax.sample_posterior`][]).
    """

    unknowns: list
    values: np.ndarray
    standard_errors: np.ndarray
    identifiable: np.ndarray
    notes: list
    loss_history: np.ndarray
    loss: float
    starts: np.ndarray
    measured: MeasuredSpectrum
    fitted: MeasuredSpectrum | None
    waviness: tuple
    wall_seconds: float
    evaluations: int
    iterations: int
    converged: bool
    message: str
    result: RESULTS = field(default_factory=lambda: RESULTS.successful)
    lines: list = field(default_factory=list)
    start_values: np.ndarray | None = None
    method: str = "time"
    check: dict | None = None
    misfit: str = "log"
    noise: NoiseFloor | None = None
    information: dict = field(default_factory=dict)
    nuisance: dict = field(default_factory=dict)
    problem: object = None
    theta: np.ndarray | None = None
    hessian: np.ndarray | None = None
    covariance: np.ndarray | None = None

    def table(self) -> str:
        rows = []
        for u, v, s, ok in zip(self.unknowns, self.values, self.standard_errors, self.identifiable):
            if u.kind == "amplitude":
                val = (
                    f"{v * 1e6:10.5f} um +- {s * 1e6:.5f}"
                    if ok
                    else f"{v * 1e6:10.5f} um (not identifiable)"
                )
            else:
                val = (
                    f"{np.degrees(v):10.3f} deg +- {np.degrees(s):.3f}"
                    if ok
                    else "not identifiable"
                )
            rows.append(f"{u.name:45s} {val}")
        for name, d in self.nuisance.items():
            val = (f"{d['value']:10.5f} +- {d['standard_error']:.5f}" if d["identifiable"]
                   else f"{d['value']:10.5f} (held by its prior)")  # fmt: skip
            if d["identifiable"] and not d["informed"]:
                val += " (the prior's: the data do not inform it)"
            extra = f" ({d['speed_rpm']:.1f} rpm)" if name == "speed" else ""
            rows.append(f"{'nuisance ' + name:45s} {val}{extra}")
        rows.append(
            f"  {self.message}: {self.iterations} iterations, {self.evaluations} "
            f"evaluations, loss {self.loss:.4e}, {self.wall_seconds:.1f} s"
        )
        return "\n".join(rows + [f"  {n}" for n in self.notes])

    def plot(self, channel=None, fmax=4000.0):
        """Measured vs fitted spectrum of one channel, and the loss history."""
        from .plots import plot_identification

        return plot_identification(self, channel, fmax)


def identify(
    model: RotorModel,
    measured: MeasuredSpectrum,
    unknowns: list,
    template: tuple,
    initial=None,
    *,
    sample_rate: float | None = None,
    transient: float = 0.02,
    optimiser: str = "levenberg-marquardt",
    steps: int = 40,
    learning_rate: float = 0.05,
    starts: int = 1,
    seed: int = 0,
    band_bins: float = 2.0,
    amplitude: str | None = None,
    misfit: str | None = None,
    exclude: Exclusions | None = None,
    noise_floor: dict | None = None,
    broadband_weight: float = 1e-3,
    rtol: float = 1e-7,
    atol: float = 1e-9,
    tolerance: float = 1e-3,
    xtol: float = 1e-5,
    progress: bool = True,
    throw: bool = True,
    method: str = "time",
    final_check: bool | None = None,
    nuisance: Nuisance | None = None,
    model_error: float = 0.0,
) -> IdentificationResult:
    """Identify waviness amplitudes/phases from a measured spectrum.

    **Arguments:**

    - `model`: [`bearingjax.RotorModel`][] of the spindle ([`bearingjax.prepare`][]).
    - `measured`: [`bearingjax.MeasuredSpectrum`][] (magnitude or complex). Its grid and sample rate
      fix the record: duration `1/df`, `sample_rate/df` samples; the grid may stop below
      Nyquist. The simulation runs `transient` seconds first.
    - `unknowns`: list of [`bearingjax.Unknown`][].
    - `template`: waviness tuple (one [`bearingjax.Waviness`][] per bearing) holding the known
      values and the structure (orders) of the unknown ones.
    - `initial`: starting values (physical units: m, rad), default the template's.
    - `sample_rate`: of the measured record (Hz) when `measured` carries none (else it must
      agree with it).
    - `optimiser`:
        - `"levenberg-marquardt"` (default): Gauss-Newton steps with Marquardt's damping on
          the forward-mode Jacobian of the residuals (the same Jacobian gives the standard
          errors). The misfit is a sum of squares of few unknowns, the case Gauss-Newton is
          made for: 3 iterations on twin experiments 1 and 2 against 8-12 for L-BFGS, and
          the fastest in wall time (`experiments/benchmark_identify.py`);
        - `"lbfgs"`: optax L-BFGS directions with a backtracking (Armijo) line search and
          expansion; every trial point is one evaluation of one compiled loss-and-gradient
          program (reverse mode);
        - `"adam"`: optax Adam with an exponentially decaying learning rate `learning_rate`.
    - `steps`: most iterations.
    - `starts`: number of starts; extra starts draw the unknown phases uniformly at random and
      scale the starting amplitudes by random factors in [1/2, 2] (multi-start), all evaluated
      together with `vmap` in one compiled program; the best is returned.
    - `band_bins`: half-width of the bands around the unknowns' lines (bins).
    - `misfit`: what is minimised in the bands around the unknowns' lines:
        - `"likelihood"` (the default where the floor can be estimated, i.e. at least 8
          bins lie 3 bins away from every predicted line; otherwise `"log"`, or `"linear"` with
          `method="linear"`, whose model lacks the weak second-order lines that a log misfit
          would chase: on case 1 at 1 um, 30 % high with `"log"`): the negative
          log-likelihood under the statistics of what is measured, with each channel's
          noise floor `sigma(f)` estimated from the record ([`bearingjax.estimate_noise`][])
          or given (`noise_floor`): Gaussian for complex spectra, Rice for magnitudes (a bin
          at the noise floor carries almost no information about a line under it, so a
          channel that holds only noise cannot move the fit). The standard errors come from
          the Fisher information with the window's correlation between bins (a sandwich, by
          drawing the noise the spectrum definition makes), not from the residual scatter;
          `information` says which channels carried the information;
        - `"log"`: relative errors of magnitudes, every line counts, floor 60 dB below the
          strongest band bin (the default before the likelihood; right for spectra with
          relative, multiplicative noise);
        - `"linear"`: absolute errors of magnitudes, normalised by the strongest band bin: the
          strong lines dominate.
      For `"log"`/`"linear"` complex spectra are compared on their real and imaginary parts,
      normalised by the strongest band bin, and the standard errors scale with the residual
      scatter. `amplitude` is the former name of this argument.
    - `exclude`: [`bearingjax.Exclusions`][]: lines the model lacks (shaft orders, mains and
      its harmonics, any frequencies) left out of the bands, the broadband term and the
      floor; strong unpredicted lines are detected and left out too (`result.notes`).
    - `noise_floor`: `{channel: sigma}` (per real component; a number or one value per bin)
      instead of the estimate.
    - `broadband_weight`: weight of the whole-spectrum term (linear amplitude).
    - `rtol`, `atol`: tolerances of the simulation.
    - `tolerance`: stop when an iteration lowers the loss by less than this fraction of it (at
      the optimum the loss is the noise; 1e-3 leaves an error of about 0.03 standard errors).
    - `xtol`: or when no unknown moves by more than this (log amplitude, or radians).
    - `progress`: print iteration, loss, parameters and time.
    - `throw`: True raises [`bearingjax.SolverError`][] when the optimiser stops before converging
      (or the simulation fails at every start); False returns the result with its code.
    - `method`: how the model spectra are computed. `"time"` (default): the Diffrax time
      solve, every line of Tables 3-5. `"linear"`: the first-order frequency-domain path
      ([`bearingjax.linear_response`][]; the record is synthesised from its lines at the
      record's sample times and analysed as a simulated one), no time stepping: a fast first
      pass for small waviness, whose result is a good `initial` for a `"time"` refinement
      (`notebooks/03_identification.ipynb`). It has none of the second-order lines (Tables
      4-5) and no start-up transient; it refuses (`SolverError`) spindles whose stiffness
      depends on the cage angle, as [`bearingjax.linearise`][] does. `rtol`/`atol` are unused.
      `"spectral"`: the spectral engine ([`bearingjax.spectral_response`][]: second-order lines
      too, so the log misfit is its default as with `"time"`), the record synthesised from its
      lines likewise: the steady state, without the time solve's start-up transient.
    - `final_check`: evaluate the time solve (every line, this `transient`, `rtol`, `atol`) at
      the fitted values and report it in `check` (one time solve, and its compilation the first
      time); default True with `method="spectral"`, False otherwise (with `"time"` it is the
      fit itself). A `difference` of more than a few percent says the fast model does not hold
      for this spectrum: refine with `method="time"` from these values.
    - `nuisance`: [`bearingjax.Nuisance`][]: the shaft speed, a damping factor and the
      channels' gains fitted
      beside the unknowns under Gaussian priors on their logarithms (the relative standard
      deviations given), their uncertainty carried into the unknowns' standard errors; the
      speed first found by a search (a speed 1 % off moves the lines by bins), the model then
      prepared at the speed found. Needs the likelihood misfit; a fitted speed needs
      `method="spectral"` or `"linear"` (the final check runs the time solve at the fitted
      speed). Results in `nuisance`.
    - `model_error`: the model's own relative error on a line (e.g. 0.01: its lines are
      right to 1 %), added in quadrature to the noise in every band bin as `model_error x
      |measured|` (likelihood misfit): the fit does not trust a line beyond the model's
      accuracy (a noise-free record gets standard errors of about `model_error / sqrt(bins)`
      rather than 0). Default 0: the noise alone.

    **Returns:** [`bearingjax.IdentificationResult`][].

    **Raises:** ValueError for bad input, refused before anything is compiled: NaN or inf
    starts, amplitudes <= 0 or > 1 mm (micrometres given as metres), no sample rate; and at
    the first evaluation: line levels of the model and the measurement 1000x apart (units), a
    misfit with zero derivatives. [`bearingjax.SolverError`][] as for `throw`.

    The first call with a given structure (model, unknowns, template orders, channels, grid)
    compiles the loss and its derivatives (about 20-40 s); later calls of the same structure
    reuse them.
    """
    t_start = time.perf_counter()
    if method not in ("time", "linear", "spectral"):
        raise ValueError(f"method must be 'time', 'spectral' or 'linear', got {method!r}")
    if final_check is None:
        final_check = method == "spectral"
    if amplitude is not None and misfit is not None and amplitude != misfit:
        raise ValueError(f"amplitude={amplitude!r} and misfit={misfit!r} disagree; give misfit")
    amplitude = misfit if misfit is not None else amplitude
    auto = amplitude is None
    amplitude = "likelihood" if auto else amplitude
    unknowns, template = _check_arguments(
        model, measured, unknowns, template, optimiser, starts, steps, transient, amplitude
    )
    measured.record(sample_rate)  # refuse a missing or contradicting sample rate up front
    x0 = _check_initial(initial, template, unknowns)
    check_nuisance(nuisance, method, misfit if misfit is not None else amplitude, auto)
    if not (np.isfinite(model_error) and 0.0 <= model_error < 1.0):
        raise ValueError(f"model_error must lie in [0, 1) (relative), got {model_error!r}")
    # What the data cannot say: held at the starting values, never fitted.
    start = set_values(template, unknowns, jnp.asarray(x0))
    nominal = model
    model, lin, searched, exponents, trials = speed_search(
        model, measured, start, nuisance, method, sample_rate, transient, progress, exclude
    )
    noise = _noise(measured, model, start, exclude, noise_floor, "log" if auto else amplitude)
    if auto and noise is None:  # no bins away from the lines: no noise statistics to use
        if nuisance is not None:
            raise ValueError(
                "nuisance: the nuisances' priors need the likelihood misfit, and its noise "
                "floor cannot be estimated here (fewer than 8 bins lie 3 bins away from every "
                "predicted line); give noise_floor="
            )
        amplitude = "linear" if method == "linear" else "log"
    blind = unseen(model, measured, unknowns, start, band_bins, noise)
    held = blind | phases_unseen(model, measured, unknowns, start, band_bins)
    template = set_values(template, [unknowns[i] for i in held], jnp.asarray(x0[list(held)]))
    fit = [i for i in range(len(unknowns)) if i not in held]
    seen = [u for i, u in enumerate(unknowns) if i not in blind]  # their lines make the bands
    done = partial(_merge, unknowns, x0, held, measured, model, t_start, method=method,
                   misfit=amplitude, noise=noise)  # fmt: skip
    if not seen:
        return done(None, template)
    sub = tuple(unknowns[i] for i in fit) or tuple(seen)  # (all held: evaluate, fit nothing)
    params, sig = (nuisance.parameters(tuple(measured.channels)) if nuisance is not None and fit
                   else ((), np.zeros(0)))  # fmt: skip
    pb = make_problem(model, measured, template, seen, sub + params, transient, band_bins,
                      broadband_weight, rtol, atol, amplitude, sample_rate,
                      method, noise, lin, model_error)  # fmt: skip
    if params:
        mean = np.array([-np.log(searched) if u.kind == "speed" else 0.0 for u in params])
        index = tuple(range(len(sub), len(sub) + len(params)))
        pb = dataclasses.replace(pb, prior_index=index, prior_mean=jnp.asarray(mean),
                                 prior_sigma=jnp.asarray(sig),
                                 speed_exponents=exponents)  # fmt: skip
        if nuisance.preload is not None:
            pb = dataclasses.replace(pb, preload_slope=preload_slope(pb.linear, model))
    if not fit:
        return done(_evaluate(pb, x0, seen, unknowns), template)
    if progress:
        print(f"  identify: {len(fit)} unknowns fitted ({len(held)} held), {starts} start(s), "
              f"{optimiser}; {pb.band_size} band residuals in {len(pb.names)} channel(s); the "
              "first call of a structure compiles (tens of seconds)", flush=True)  # fmt: skip
    thetas = _starts(to_theta(x0[fit], sub), is_amplitude(sub), starts, seed)
    thetas = np.concatenate([thetas, np.zeros((thetas.shape[0], len(params)))], axis=1)
    fit_kw = dict(steps=steps, learning_rate=learning_rate, tolerance=tolerance, xtol=xtol,
                  progress=progress, t_start=t_start)  # fmt: skip
    base, passes = 1.0, 1  # the preload's factor the model is prepared at; fits run
    try:
        out = _fit(optimiser, pb, thetas, template, measured.is_complex, **fit_kw)
        # A fitted preload away from the model's: prepare the model there and fit again from
        # the values found (the interpolation in the preload then spans a fraction of a %).
        while pb.preload_slope is not None and passes < 3:
            j = len(sub) + [u.kind for u in params].index("preload")
            rho = float(out["values"][j])
            if abs(np.log(rho)) < 1e-3:
                break
            base *= rho
            model, lin = relinearised(pb.linear, model, 1.0, rho)
            mean = np.asarray(pb.prior_mean).copy()
            mean[j - len(sub)] = -np.log(base)
            pb = dataclasses.replace(pb, model=model, linear=lin, prior_mean=jnp.asarray(mean),
                                     preload_slope=preload_slope(lin, model))  # fmt: skip
            theta = to_theta(np.asarray(out["values"]), sub + params)
            theta[j] = 0.0
            out = _fit(optimiser, pb, theta[None], template, measured.is_complex, **fit_kw)
            passes += 1
    except SolverError as e:
        if throw:
            raise
        return done(None, template, result=e.result, message=str(e))
    waviness = out.pop("waviness")
    out["nuisance"] = split_nuisance(out, params, sig, len(sub), searched, nominal)
    if "preload" in out["nuisance"]:
        d = out["nuisance"]["preload"]
        n0 = float(nominal.spindle.preload)
        d.update(value=d["value"] * base, standard_error=d["standard_error"] * base,
                 passes=passes, preload_n=n0 * d["value"] * base)  # fmt: skip
    if "speed" in out["nuisance"]:
        d = out["nuisance"]["speed"]
        d["scaling_error"] = scaling_error(pb, model, d["value"] / searched, waviness)
        if trials is not None:
            d["search_factors"], d["search_scores"] = (list(map(float, x)) for x in trials)
    if final_check and method != "time":
        factor = out["nuisance"].get("speed", {}).get("value", 1.0)
        rho = out["nuisance"].get("preload", {}).get("value", 1.0)
        tmodel = model_at_speed(nominal, factor, rho) if (factor, rho) != (1.0, 1.0) else nominal
        if "damping" in out["nuisance"]:
            tmodel = scale_damping(tmodel, out["nuisance"]["damping"]["value"])
        gains = tuple(u for u in params if u.kind == "gain")
        tpb = make_problem(tmodel, measured, template, seen, sub + gains, transient, band_bins,
                           broadband_weight, rtol, atol, amplitude, sample_rate,
                           "time", noise, None, model_error)  # fmt: skip
        g = [out["nuisance"][f"gain[{u.channel}]"]["value"] for u in gains]
        theta = np.concatenate([to_theta(np.asarray(out["values"]), sub), np.log(g)])
        out["check"] = _time_check(tpb, pb, out, theta, progress)
    res = done(out, waviness, fit=fit)
    if throw and not res.converged:
        reason = RESULTS._index_to_message[int(res.result._value)]
        raise SolverError(f"identify: {reason} ({res.message} after {res.iterations} "
                          f"iterations, loss {res.loss:.4e}); pass a larger steps= or "
                          "throw=False", res.result)  # fmt: skip
    return res


def _fit(optimiser, pb, thetas, template, is_complex, **kw) -> dict:
    """Run the optimiser and assess the best start: the fit's fields for `_merge`."""
    thetas, losses, history, iters, evals, message = run(optimiser, pb, thetas, **kw)
    best = int(np.nanargmin(np.where(np.isfinite(losses), losses, np.nan)))
    a = assess(pb, template, is_complex, thetas[best])
    return dict(
        values=a.values, standard_errors=a.standard_errors, identifiable=a.identifiable,
        notes=a.notes, spectra=a.spectra, waviness=a.waviness, information=a.information,
        problem=pb, theta=np.asarray(thetas[best]), hessian=a.hessian, covariance=a.covariance,
        loss_history=history[:, best],
        loss=float(losses[best]), starts=np.asarray(losses), evaluations=int(evals),
        iterations=int(iters[best]), message=str(message[best]),
        start_values=_wrap(np.array(to_values(jnp.asarray(thetas), pb.unknowns)), pb.unknowns),
    )  # fmt: skip


def _noise(measured, model, start, exclude, noise_floor, misfit):
    """The noise floor and the exclusions: needed by the likelihood, used by every misfit for
    the exclusions; None for the other misfits where the floor cannot be estimated."""
    if exclude is not None and not isinstance(exclude, Exclusions):
        raise ValueError(f"exclude must be a bearingjax.Exclusions, got {type(exclude).__name__}")
    try:
        return estimate_noise(measured, model, start, exclude, noise_floor)
    except ValueError:
        if misfit == "likelihood" or exclude is not None or noise_floor is not None:
            raise
        return None


def _check_arguments(
    model, measured, unknowns, template, optimiser, starts, steps, transient, amplitude
):
    """Refuse bad arguments, naming them; returns `unknowns` and `template` as tuples."""
    if not unknowns:
        raise ValueError("unknowns: give at least one parameter to identify")
    unknowns, template = tuple(unknowns), tuple(template)
    nb = len(model.bearings)
    if len(template) != nb:
        raise ValueError(
            f"template: one Waviness (or None) per bearing ({nb}), got {len(template)}"
        )
    for u in unknowns:
        if not 0 <= u.bearing < nb:
            raise ValueError(f"{u.name}: bearing must be in 0..{nb - 1}")
        if template[u.bearing] is None:
            raise ValueError(f"{u.name}: the template has no waviness for bearing {u.bearing}")
        comp = getattr(template[u.bearing], u.component)
        if u.order not in comp.orders:
            raise ValueError(
                f"{u.name}: order {u.order} is not in the template {comp.orders}; "
                "give the template every unknown component (any starting value)"
            )
        if (
            u.component == "balls"
            and u.ball is not None
            and not 0 <= u.ball < comp.amplitudes.shape[0]
        ):
            raise ValueError(f"{u.name}: ball must be in 0..{comp.amplitudes.shape[0] - 1}")
    if len(set(unknowns)) != len(unknowns):
        raise ValueError("unknowns: each parameter may appear only once")
    valid = channel_names(model)
    bad = [k for k in measured.channels if k not in valid and parse_station(k) is None]
    if bad:
        raise ValueError(f"measured channels {bad} are not model channels; valid: {valid}, "
                         "or a rotor station 'x@<m>', 'y@<m>', 'z@<m>'")  # fmt: skip
    if optimiser not in OPTIMISERS:
        raise ValueError(f"optimiser must be one of {OPTIMISERS}, got {optimiser!r}")
    if starts < 1 or steps < 1:
        raise ValueError(f"starts ({starts}) and steps ({steps}) must be >= 1")
    if transient < 0:
        raise ValueError(f"transient must be >= 0 s, got {transient}")
    if amplitude not in ("likelihood", "log", "linear"):
        raise ValueError(f"misfit must be 'likelihood', 'log' or 'linear', got {amplitude!r}")
    for k, w in enumerate(template):
        for name in COMPONENTS if w is not None else ():
            a = np.asarray(getattr(w, name).amplitudes)
            if a.size and not np.all(np.isfinite(a)):
                raise ValueError(f"template: bearing {k} {name} amplitudes contain NaN or inf")
            if a.size and np.max(np.abs(a)) > _AMPLITUDE_LIMIT:
                raise ValueError(
                    f"template: bearing {k} {name} amplitudes up to "
                    f"{np.max(np.abs(a)):g} m look like micrometres; give metres, "
                    "e.g. 1e-6"
                )
    return unknowns, template


def _check_initial(initial, template, unknowns) -> np.ndarray:
    """The starting values, refused with the likely cause when implausible."""
    x0 = (
        template_values(template, unknowns)
        if initial is None
        else np.asarray(initial, float).reshape(-1)
    )
    if x0.shape != (len(unknowns),):
        raise ValueError(f"initial: {len(unknowns)} values (one per unknown), got {x0.size}")
    amp = is_amplitude(unknowns)
    names = lambda sel: ", ".join(f"{u.name} = {v:g}" for u, v, s in zip(unknowns, x0, sel) if s)  # noqa: E731
    if not np.all(np.isfinite(x0)):
        raise ValueError(f"initial: NaN or inf starting values ({names(~np.isfinite(x0))})")
    if np.any(x0[amp] <= 0):
        raise ValueError(
            "initial amplitudes must be > 0 m (amplitudes are fitted as "
            f"logarithms): {names(amp & (x0 <= 0))}"
        )
    if np.any(x0[amp] > _AMPLITUDE_LIMIT):
        raise ValueError(
            "starting amplitudes look like micrometres; give metres, e.g. 1e-6 "
            f"({names(amp & (x0 > _AMPLITUDE_LIMIT))})"
        )
    return x0


def _starts(theta0, amp, starts, seed) -> np.ndarray:
    """The batch of starts: the given one, then random phases and amplitudes within 2x."""
    rng = np.random.default_rng(seed)
    thetas = [theta0]
    for _ in range(starts - 1):
        t = theta0.copy()
        t[~amp] = rng.uniform(-np.pi, np.pi, (~amp).sum())
        t[amp] += rng.uniform(-np.log(2.0), np.log(2.0), amp.sum())
        thetas.append(t)
    return np.stack(thetas)


def _wrap(values, unknowns) -> np.ndarray:
    """Phases to (-pi, pi], amplitudes as they are."""
    amp = is_amplitude(unknowns)
    return np.where(amp, values, np.mod(values + np.pi, 2 * np.pi) - np.pi)


def _time_check(tpb, pb, out, theta, progress) -> dict:
    """The time solve at the fitted parameters `theta` (of `tpb`): its loss, its spectra, and
    their largest difference from the fit's model spectra in the bands (over the strongest band
    bin)."""
    loss, spectra = forward(jnp.asarray(theta)[None], tpb)
    band = np.asarray(pb.band)
    diff, time_spectra = {}, {}
    for k, s in zip(pb.names, spectra):
        t = np.asarray(s[0])
        m = np.asarray(out["spectra"][k])
        top = np.max(np.abs(m)[band])
        if pb.sigma is not None:  # a channel whose lines are under its noise: against the noise
            top = max(top, 3.0 * float(np.max(np.asarray(pb.sigma[pb.names.index(k)]))))
        diff[k] = float(np.max(np.abs(np.abs(t) - np.abs(m))[band]) / top)
        time_spectra[k] = t
    check = dict(method="time", loss=float(np.asarray(loss)[0]), fit_loss=float(out["loss"]),
                 difference=diff, spectra=time_spectra)  # fmt: skip
    if progress:
        worst = max(diff.values())
        print(f"  identify: final check by the time solve: loss {check['loss']:.4e} (fit "
              f"{check['fit_loss']:.4e}), band spectra within {worst:.2%} of the fit's model",
              flush=True)  # fmt: skip
    return check


def _evaluate(pb, x0, seen, unknowns) -> dict:
    """One forward evaluation at the start (every unknown held): the model spectra and loss."""
    idx = [unknowns.index(u) for u in seen]
    loss, spectra = forward(jnp.asarray(to_theta(x0[idx], seen))[None], pb)
    loss = np.asarray(loss)
    return dict(
        spectra={k: np.asarray(v[0]) for k, v in zip(pb.names, spectra)},
        loss_history=loss,
        loss=float(loss[0]),
        starts=loss,
        evaluations=1,
        message="nothing to fit",
    )


def _merge(
    unknowns,
    x0,
    held,
    measured,
    model,
    t_start,
    fitted,
    waviness,
    fit=(),
    result=RESULTS.successful,
    message="nothing to fit",
    method="time",
    misfit="log",
    noise=None,
) -> IdentificationResult:
    """The result over all unknowns: the fitted ones from `fitted` (a dict of the fit's
    fields, or None when nothing was simulated), the held ones at their starting values."""
    p = len(unknowns)
    fitted = dict(fitted or {})
    values, se, ident = x0.copy(), np.full(p, np.nan), np.zeros(p, bool)
    fit = list(fit)
    if fit:
        values[fit] = fitted.pop("values")
        se[fit] = fitted.pop("standard_errors")
        ident[fit] = fitted.pop("identifiable")
    notes = [
        f"{unknowns[i].name}: not identifiable ({why})" for i, why in held.items()
    ] + fitted.pop("notes", [])
    if noise is not None:
        notes += [
            f"unmodelled line at {fl:.2f} Hz in {ch} ({snr:.0f}x the noise): left out of the fit"
            for fl, ch, snr in noise.lines
        ]
    spectra = fitted.pop("spectra", None)
    if spectra is not None and not measured.is_complex:
        spectra = {k: np.abs(v) for k, v in spectra.items()}
    message = fitted.pop("message", message)
    converged = message.startswith("converged") or message == "nothing to fit"
    if result == RESULTS.successful and not converged:
        result = RESULTS.identification_not_converged
    loss = fitted.pop("loss", np.inf if result != RESULTS.successful else np.nan)
    return IdentificationResult(
        unknowns=list(unknowns),
        values=_wrap(values, unknowns),
        standard_errors=se,
        identifiable=ident,
        notes=notes,
        loss_history=fitted.pop("loss_history", np.zeros(0)),
        loss=loss,
        starts=fitted.pop("starts", np.zeros(0)),
        measured=measured,
        fitted=None
        if spectra is None
        else MeasuredSpectrum(
            measured.frequencies,
            spectra,
            measured.is_complex,
            dict(measured.units),
            measured.sample_rate,
        ),
        waviness=waviness,
        wall_seconds=time.perf_counter() - t_start,
        evaluations=fitted.pop("evaluations", 0),
        iterations=fitted.pop("iterations", 0),
        converged=converged and result == RESULTS.successful,
        message=message,
        result=result,
        lines=labelled_lines(model, unknowns, measured.frequencies),
        method=method,
        misfit=misfit,
        noise=noise,
        **fitted,
    )


__all__ = ["IdentificationResult", "MeasuredSpectrum", "Nuisance", "Unknown", "identify"]
