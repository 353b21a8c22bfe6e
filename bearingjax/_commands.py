"""The commands of the `bearingjax` command line (`cmd_*`, one per subcommand) and their
helpers; the parser, the exit codes and `main` are in `_cli.py`."""

from __future__ import annotations

import csv
import io
import os
import time
from pathlib import Path

EXIT_OK, EXIT_PHYSICS, EXIT_INPUT = 0, 1, 2

# ---- helpers ------------------------------------------------------------------------------------


def _load(ctx):
    from ._study import load_config

    study = load_config(ctx.args.config)
    a = ctx.args
    if getattr(a, "speed_rpm", None) is not None:
        study.spindle = study.spindle.with_speed_rpm(float(a.speed_rpm))
    if getattr(a, "out", None) is not None:
        study.output = Path(a.out).resolve()
    for flag, key in (
        ("duration", "duration"),
        ("transient", "transient"),
        ("sample_rate", "sample_rate"),
        ("solver", "solver"),
    ):
        v = getattr(a, flag, None)
        if v is not None:
            study.simulation[key] = v
    return study


def _speed_rpm(spindle):
    import numpy as np

    return float(np.asarray(spindle.speed)) * 60.0 / (2.0 * np.pi)


def _write_csv(path, header, rows):
    from ._io import atomic_write_bytes

    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    w.writerows(rows)
    return atomic_write_bytes(path, buf.getvalue().encode())


def _write_npz(path, **arrays):
    import numpy as np

    from ._io import atomic_write_bytes

    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return atomic_write_bytes(path, buf.getvalue())


def _grid(text, what):
    """`"a:b:n"` (n points from a to b) or `"a,b,c"`."""
    import numpy as np

    try:
        if ":" in text:
            a, b, n = text.split(":")
            return np.linspace(float(a), float(b), int(n))
        return np.asarray([float(x) for x in text.split(",")])
    except ValueError as e:
        raise ValueError(f"{what}: {text!r} is not 'start:stop:count' or a comma list") from e


def _campbell(bj, spindle, speeds):
    """Natural frequencies over a speed grid, one column per mode name (NaN where a mode is
    absent). At rest the rocking pair is one degenerate mode (no whirl direction): it fills
    both the backward and the forward column, so the curves start together."""
    import numpy as np

    cols: dict = {}
    for i, n in enumerate(speeds):
        for m in bj.natural_frequencies(spindle.with_speed_rpm(float(n))):
            names = [m.name]
            if not m.whirl and m.multiplicity == 2 and m.kind == "rocking":
                names = ["backward rocking", "forward rocking"]
            for name in names:
                cols.setdefault(name, np.full(len(speeds), np.nan))[i] = m.frequency
    return {"speed_rpm": np.asarray(speeds, float), **cols}


def _relative(path, out):
    """`path` as seen from the output folder `out`, e.g. ``"../case1.toml"``: result files hold
    no absolute paths (they move with their folder). None for a study built in Python; the
    file name alone where no relative path exists (another drive)."""
    if path is None:
        return None
    try:
        return Path(os.path.relpath(Path(path).resolve(), Path(out).resolve())).as_posix()
    except ValueError:
        return Path(path).name


def _safe(name):
    return "".join(c if c.isalnum() else "_" for c in name).strip("_")


# ---- commands -----------------------------------------------------------------------------------


def cmd_operating_point(ctx):
    import bearingjax as bj

    study = _load(ctx)
    sp = study.spindle
    rpm = _speed_rpm(sp)
    ctx.compiling("the preload and ball equilibrium solves")
    rows = []
    for k, b in enumerate(sp.bearings):
        op = bj.operating_point(
            b,
            float(sp.preload),
            rpm,
            centrifugal=sp.centrifugal,
            gyroscopic=sp.gyroscopic,
            rotating=sp.rotating,
            preload_mode=sp.preload_mode,
        )
        s = op.summary()
        s["bearing"] = k
        s["axial_load_n"] = float(sp.preload)
        rows.append(s)
    out = bj.io.write_json(
        study.output / "operating_point.json",
        {"config": _relative(study.path, study.output), "bearings": rows},
    )
    ctx.say(f"operating point at {rpm:.1f} rpm, preload {float(sp.preload):.1f} N")
    for s in rows:
        ctx.say(
            f"  bearing {s['bearing']}: cage {s['cage_frequency_hz']:.2f} Hz, ball spin "
            f"{s['ball_spin_frequency_hz']:.2f} Hz, contact angles inner "
            f"{s['inner_contact_angle_deg']:.2f} / outer {s['outer_contact_angle_deg']:.2f} "
            "deg"
        )
    ctx.say(f"wrote {out}")
    return EXIT_OK


def cmd_modes(ctx):
    import numpy as np

    import bearingjax as bj

    study = _load(ctx)
    sp = study.spindle
    ctx.compiling("the operating point and stiffness")
    modes = bj.natural_frequencies(sp)
    table = [
        {
            "name": m.name,
            "kind": m.kind,
            "whirl": m.whirl,
            "multiplicity": m.multiplicity,
            "frequency_hz": m.frequency,
        }
        for m in modes
    ]
    files = [
        bj.io.write_json(
            study.output / "modes.json",
            {
                "config": _relative(study.path, study.output),
                "speed_rpm": _speed_rpm(sp),
                "modes": table,
            },
        )
    ]
    ctx.say(f"natural frequencies at {_speed_rpm(sp):.1f} rpm:")
    for m in table:
        ctx.say(
            f"  {m['name']:18s} {m['frequency_hz']:10.2f} Hz"
            + (f" (x{m['multiplicity']})" if m["multiplicity"] > 1 else "")
        )
    if ctx.args.campbell:
        speeds = _grid(ctx.args.campbell, "--campbell")
        if np.any(speeds < 0):
            raise ValueError(f"--campbell: speeds must be >= 0 rpm, got {speeds.min()}")
        data = _campbell(bj, sp, speeds)
        names = [k for k in data if k != "speed_rpm"]
        files.append(
            bj.io.write_json(
                study.output / "campbell.json",
                {k: [None if x != x else float(x) for x in v] for k, v in data.items()},
            )
        )
        files.append(
            _write_csv(
                study.output / "campbell.csv",
                ["speed_rpm"] + names,
                np.column_stack([speeds] + [data[k] for k in names]).tolist(),
            )
        )
        if not ctx.args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(6, 4))
            for k in names:
                ax.plot(speeds, data[k], label=k)
            ax.plot(speeds, speeds / 60.0, "k:", label="1x shaft")
            ax.set(xlabel="speed (rpm)", ylabel="frequency (Hz)", title="Campbell diagram")
            ax.legend(fontsize=8)
            files.append(bj.io.save_figure(fig, study.output / "campbell.png", dpi=120))
            plt.close(fig)
        ctx.say(f"Campbell diagram over {len(speeds)} speeds, {speeds[0]:.0f}-{speeds[-1]:.0f} rpm")
    for f in files:
        ctx.say(f"wrote {f}")
    return EXIT_OK


def cmd_simulate(ctx):
    import numpy as np

    import bearingjax as bj

    study = _load(ctx)
    s = dict(study.simulation)
    channels = ctx.args.channels.split(",") if ctx.args.channels else s.pop("channels", None)
    s.pop("channels", None)
    nd = s.pop("numerical_damping", 1e-5)
    duration = s.pop("duration", 0.25)
    ctx.compiling("the time simulation")
    t0 = time.perf_counter()
    model = bj.prepare(study.spindle, numerical_damping=nd)
    res = bj.simulate(model, study.waviness, duration, progress=not ctx.quiet, **s)
    wall = time.perf_counter() - t0
    chans = res.channels()
    if channels is None:
        channels = [f"{n}[{k}]" for k in range(len(study.spindle.bearings)) for n in ("Fz", "Fx")]
    missing = [c for c in channels if c not in chans]
    if missing:
        raise ValueError(f"channels {missing} not in the simulation's channels {list(chans)}")
    dt = float(res.dt)
    out = study.output
    files = [
        _write_npz(
            out / "signals.npz",
            time_s=np.asarray(res.ts),
            **{c: np.asarray(chans[c]) for c in channels},
        )
    ]
    spectra, peaks, rows = {}, {}, []
    for c in channels:
        spec = bj.amplitude_spectrum(np.asarray(chans[c]), dt, name=c)
        spectra[c] = spec
        pk = bj.labelled_peaks(spec, res.model, study.waviness)
        peaks[c] = bj.peak_table(pk)
        rows += [
            [
                c,
                p["frequency_hz"],
                p["amplitude"],
                p["level_db"],
                p["label"],
                p["direction"],
                p["source"],
            ]
            for p in peaks[c]
        ]
        if not ctx.args.no_plots:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            ax = bj.plot_spectrum(spec, pk, title=f"{c}: {study.title}")
            files.append(bj.io.save_figure(ax.figure, out / f"spectrum_{_safe(c)}.png", dpi=110))
            plt.close(ax.figure)
    f0 = next(iter(spectra.values())).frequencies
    files.append(
        _write_csv(
            out / "spectra.csv",
            ["frequency_hz"] + channels,
            np.column_stack([f0] + [spectra[c].amplitudes for c in channels]).tolist(),
        )
    )
    files.append(
        _write_npz(
            out / "spectra.npz", frequency_hz=f0, **{c: spectra[c].amplitudes for c in channels}
        )
    )
    files.append(bj.io.write_json(out / "peaks.json", peaks))
    files.append(
        _write_csv(
            out / "peaks.csv",
            ["channel", "frequency_hz", "amplitude", "level_db", "label", "direction", "source"],
            rows,
        )
    )
    summary = {
        "config": _relative(study.path, study.output),
        "speed_rpm": _speed_rpm(study.spindle),
        "duration_s": duration,
        "dt_s": dt,
        "samples": int(res.ts.shape[0]),
        "steps": int(res.steps),
        "rejected_steps": int(res.rejected_steps),
        "wall_s": wall,
        "channels": channels,
        **{k: v for k, v in s.items()},
    }
    files.append(bj.io.write_json(out / "summary.json", summary))
    ctx.say(
        f"simulated {duration} s ({summary['samples']} samples, {summary['steps']} steps) "
        f"in {wall:.1f} s"
    )
    for c in channels:
        top = ", ".join(f"{p['frequency_hz']:.0f} Hz {p['label'] or '?'}" for p in peaks[c][:3])
        ctx.say(f"  {c}: {len(peaks[c])} peaks; strongest: {top}")
    ctx.say(f"wrote {len(files)} files to {out}")
    return EXIT_OK


def cmd_identify(ctx):
    import numpy as np

    import bearingjax as bj

    from ._identify.measured import MeasuredSpectrum

    study = _load(ctx)
    idn = study.identification
    if idn is None:
        raise ValueError(f"{study.path}: no [identification] table")
    if not idn["unknowns"]:
        raise ValueError(f"{study.path}: [identification] has no [[identification.unknowns]]")
    if idn.get("measured"):
        p = Path(idn["measured"])
        if p.suffix.lower() == ".npz":
            measured = MeasuredSpectrum.load_npz(p)
        elif p.suffix.lower() == ".csv":
            measured = MeasuredSpectrum.load_csv(p)
        else:
            from ._readers import read_measured

            measured = read_measured(p).spectrum()
    elif study.measured:
        from ._readers import read_measured_table

        measured = read_measured_table(study.measured)
    else:
        raise ValueError(
            f"{study.path}: [identification] measured = <file> or a [measured] table is needed"
        )
    unknowns = [u for u, _ in idn["unknowns"]]
    inits = [v for _, v in idn["unknowns"]]
    initial = None if all(v is None for v in inits) else inits
    if initial is not None and any(v is None for v in initial):
        raise ValueError("give initial_um/initial_deg for every unknown or for none")
    kw = {k: v for k, v in idn.items()
          if k not in ("measured", "unknowns", "damping_ratio", "posterior")}  # fmt: skip
    if ctx.args.method:
        kw["method"] = ctx.args.method
    nd = study.simulation.get("numerical_damping", 1e-5)
    ctx.compiling("the identification's simulation and Jacobian")
    zeta = idn.get("damping_ratio")
    damping = None if zeta is None else bj.modal_damping(study.spindle, zeta)
    model = bj.prepare(study.spindle, numerical_damping=nd, damping=damping)
    fit = bj.identify(
        model,
        measured,
        unknowns,
        template=study.waviness,
        initial=initial,
        progress=not ctx.quiet,
        **kw,
    )
    out = study.output
    rows = [
        {
            "unknown": u.name,
            "bearing": u.bearing,
            "component": u.component,
            "order": u.order,
            "kind": u.kind,
            "ball": u.ball,
            "value_si": float(v),
            "standard_error_si": float(e),
            "identifiable": bool(ok),
        }
        for u, v, e, ok in zip(fit.unknowns, fit.values, fit.standard_errors, fit.identifiable)
    ]
    files = [
        bj.io.write_json(
            out / "identification.json",
            {
                "config": _relative(study.path, study.output),
                "unknowns": rows,
                "loss": float(fit.loss),
                "converged": bool(fit.converged),
                "iterations": int(fit.iterations),
                "message": fit.message,
                "notes": list(fit.notes),
                "wall_s": float(fit.wall_seconds),
                "loss_history": np.asarray(fit.loss_history),
                "method": fit.method,
                "misfit": fit.misfit,
                "information": fit.information,
                "unmodelled_lines": []
                if fit.noise is None
                else [
                    {"frequency_hz": fl, "channel": ch, "level_over_noise": snr}
                    for fl, ch, snr in fit.noise.lines
                ],
                "nuisance": fit.nuisance,
                "time_check": None
                if fit.check is None
                else {k: v for k, v in fit.check.items() if k != "spectra"},
            },
        )
    ]
    files.append(fit.fitted.save_npz(out / "fitted_spectrum.npz"))
    if not ctx.args.no_plots:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig = fit.plot()
        fig = getattr(fig, "figure", fig)
        if isinstance(fig, tuple):
            fig = fig[0]
        files.append(bj.io.save_figure(fig, out / "identification.png", dpi=110))
        plt.close("all")
    ctx.say(fit.table())
    if idn.get("posterior") is not None and fit.converged:
        files += _posterior(ctx, fit, idn["posterior"], out)
    for f in files:
        ctx.say(f"wrote {f}")
    return EXIT_OK if fit.converged else EXIT_PHYSICS


def _posterior(ctx, fit, options, out) -> list:
    """`[identification.posterior]`: NUTS after the fit; posterior.json and posterior.png."""
    import bearingjax as bj

    ctx.compiling("the NUTS sampler on the fit's likelihood")
    post = bj.sample_posterior(fit, progress=not ctx.quiet, **options)
    iv, gn = post.interval(), post.fit_interval()
    rows = []
    for i, (name, kind) in enumerate(zip(post.names, post.kinds)):
        rows.append({
            "parameter": name, "kind": kind, "mean_si": float(post.mean()[i]),
            "std_si": float(post.std()[i]), "interval_95_si": [float(x) for x in iv[i]],
            "gauss_newton_95_si": [float(x) for x in gn[i]], "rhat": float(post.rhat[i]),
            "ess": float(post.ess[i]),
        })  # fmt: skip
    summary = {
        "parameters": rows, "chains": int(post.samples.shape[0]),
        "draws": int(post.samples.shape[1]), "adjusted": post.adjusted,
        "divergences": post.divergences, "acceptance": [float(a) for a in post.acceptance],
        "converged": post.converged, "notes": post.notes, "wall_s": post.wall_seconds,
    }  # fmt: skip
    files = [bj.io.write_json(out / "posterior.json", summary)]
    if not ctx.args.no_plots:
        import matplotlib.pyplot as plt

        files.append(bj.io.save_figure(post.plot(), out / "posterior.png", dpi=110))
        plt.close("all")
    ctx.say(post.table())
    return files


def cmd_export_ross(ctx):
    import numpy as np

    import bearingjax as bj

    from ._coefficients import bearing_coefficients

    study = _load(ctx)
    sp = study.spindle
    rpm = _speed_rpm(sp)
    speeds = (
        _grid(ctx.args.speeds_rpm, "--speeds-rpm")
        if ctx.args.speeds_rpm
        else np.linspace(0.0, 1.5 * rpm, 16)
    )
    ctx.compiling("the operating point and stiffness")
    coefs = bearing_coefficients(
        sp, speeds, numerical_damping=study.simulation.get("numerical_damping", 1e-5)
    )
    out = study.output
    files = [
        bj.io.write_json(
            out / "bearing_coefficients.json",
            {
                "config": _relative(study.path, study.output),
                "bearings": [c.as_dict() for c in coefs],
            },
        )
    ]
    files.append(
        _write_npz(
            out / "bearing_coefficients.npz",
            speeds_rpm=speeds,
            **{f"stiffness[{k}]": c.stiffness for k, c in enumerate(coefs)},
            **{f"damping[{k}]": c.damping for k, c in enumerate(coefs)},
        )
    )
    try:
        from ._ross import to_ross

        import_ok = True
    except ImportError:  # pragma: no cover
        import_ok = False
    if import_ok and not ctx.args.no_ross:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for k, c in enumerate(coefs):
                try:
                    el = to_ross(c, n=k, tag=f"bearing {k}")
                except ImportError as e:
                    ctx.say(f"ROSS not installed ({e}); wrote the coefficients only")
                    break
                p = out / f"ross_bearing_{k}.toml"
                tmp = p.with_name(f".{p.name}.tmp")
                el.save(tmp)
                os.replace(tmp, p)
                files.append(p)
    ctx.say(
        f"bearing coefficients over {len(speeds)} speeds ({speeds[0]:.0f}-{speeds[-1]:.0f} "
        "rpm); ROSS carries kxx, kyy, kxy, kyx, kzz and damping; the tilt (moment) rows "
        "are dropped"
    )
    i = int(np.argmin(abs(speeds - rpm)))
    for k, c in enumerate(coefs):
        ctx.say(
            f"  bearing {k} at {speeds[i]:.0f} rpm: kxx {c.kxx[i]:.4g} N/m, kzz {c.kzz[i]:.4g} N/m"
        )
    for f in files:
        ctx.say(f"wrote {f}")
    return EXIT_OK


def cmd_monte_carlo(ctx):
    import numpy as np

    import bearingjax as bj

    study = _load(ctx)
    mc = study.monte_carlo
    if mc is None:
        raise ValueError(f"{study.path}: no [monte_carlo] table (see `bearingjax monte-carlo -h`)")
    s = dict(study.simulation)
    duration = s.pop("duration", None)  # None: the library's defaults for the levels
    transient = s.pop("transient", None)
    sample_rate = s.pop("sample_rate", 20_000.0)
    for k in ("channels", "numerical_damping"):
        s.pop(k, None)
    n = ctx.args.samples or mc["samples"]
    method = ctx.args.method or mc["method"]
    store = mc["store"] or str(study.output / "store")
    ctx.compiling("the vmapped Monte Carlo chunk")
    model = bj.prepare(study.spindle, damping=bj.modal_damping(study.spindle, mc["damping_ratio"]))
    res = bj.monte_carlo(
        model,
        mc["distribution"],
        n,
        mc["seed"],
        chunk_size=mc["chunk_size"],
        duration=duration,
        transient=transient,
        sample_rate=sample_rate,
        store=store,
        progress=not ctx.quiet,
        workers=None if mc["workers"] == 1 else mc["workers"],
        simulate_options=(s or None) if method == "time" else None,
        method=method,
        levels=mc.get("levels", "steady"),
    )
    out = study.output
    files = [_write_npz(out / "monte_carlo_table.npz", **res.table)]
    from ._optional import available

    if available("pyarrow"):  # the same table for pandas, polars, DuckDB (extra "tables")
        files.append(res.to_parquet(out / "monte_carlo_table.parquet"))
    summary = res.summary(mc["limits"] or None)
    failures = res.failures
    files.append(
        bj.io.write_json(
            out / "monte_carlo_summary.json",
            {
                "samples": res.n_samples,
                "seed": mc["seed"],
                "store": _relative(store, out),
                "failures": failures,
                "summary": summary,
            },
        )
    )
    cols = sorted((c for c in res.levels() if "velocity" in c), key=lambda c: "radial" not in c)
    cols = cols[:6]  # the radial velocity first (ISO 15242's pickup)
    if cols and not ctx.args.no_plots:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, len(cols), figsize=(3.2 * len(cols), 3), squeeze=False)
        ok = np.asarray(res.success)
        for ax, c in zip(axes[0], cols):
            x = np.asarray(res.table[c])[ok] * 1e6
            ax.hist(x, bins=max(5, min(30, x.size // 3)), color="C0", alpha=0.8)
            if c in mc["limits"]:
                ax.axvline(mc["limits"][c] * 1e6, color="C3", label="limit")
                ax.legend(fontsize=7)
            ax.set(xlabel=f"{c} (um/s)", ylabel="samples")
        fig.tight_layout()
        files.append(bj.io.save_figure(fig, out / "monte_carlo_levels.png", dpi=110))
    n_bad = int(np.sum(~np.asarray(res.success)))
    ctx.say(f"{res.n_samples} samples, {n_bad} failed; store {store} (rerun to resume)")
    for c in cols[:3]:
        p90 = summary.get(c, {}).get("percentiles", {}).get(90)  # (estimate, low, high, cover)
        if p90 is not None:
            ctx.say(f"  {c}: P90 {float(p90[0]) * 1e6:.4g} um/s")
    if "_pass_rate" in summary:
        pr = summary["_pass_rate"]
        ctx.say(
            f"  pass rate (all {len(mc['limits'])} limits): {pr['p']:.3g}"
            f" [{pr['low']:.3g}, {pr['high']:.3g}] ({pr['k']} of {pr['n']})"
        )
    for f in files:
        ctx.say(f"wrote {f}")
    return EXIT_OK if n_bad < res.n_samples else EXIT_PHYSICS
