"""The `bearingjax` command line: a study from a TOML file, results into a folder.

Exit codes: 0 success; 1 the physics failed (`SolverError`: an equilibrium, preload or time
solve that did not converge); 2 bad input or usage (`ValueError`, a bad configuration file, a
missing file). Results are written atomically (temporary file + rename).

JAX compiles every new structure (ball count, waviness orders, solver, channel set) once; the
command line keeps the compiled programs in a persistent cache (`$BEARINGJAX_CACHE_DIR` or
`~/.cache/bearingjax/jax`; `--no-cache` turns it off), so the second run of a structure
skips XLA compilation (tracing still runs).
"""

from __future__ import annotations

import argparse
import sys

from ._cache import enable_compilation_cache

_EXAMPLE = "examples/jang_jeong_2004_case1.toml"


class _Ctx:
    def __init__(self, args):
        self.args = args
        self.quiet = getattr(args, "quiet", False)
        self.cache = None
        self._said = False

    def say(self, *a):
        if not self.quiet:
            print(*a, flush=True)

    def compiling(self, what):
        """Announce the first jitted call (stderr, so stdout stays a summary)."""
        if self._said or self.quiet:
            return
        self._said = True
        if self.cache is None:
            msg = f"compiling {what} ... (first run of this structure is slow; cache off)"
        elif any(self.cache.iterdir()):
            msg = (
                f"preparing {what} ... (programs compiled before are loaded from {self.cache};"
                " a new structure compiles once)"
            )
        else:
            msg = (
                f"compiling {what} ... (first run of this structure is slow; cached in "
                f"{self.cache} for next time)"
            )
        print(msg, file=sys.stderr, flush=True)


from ._commands import (  # noqa: E402
    EXIT_INPUT,
    EXIT_PHYSICS,
    cmd_export_ross,
    cmd_identify,
    cmd_modes,
    cmd_monte_carlo,
    cmd_operating_point,
    cmd_simulate,
)

# ---- parser -------------------------------------------------------------------------------------

_COMMANDS = {
    "operating-point": (
        cmd_operating_point,
        "operating point of every bearing (contact angles, cage and ball spin frequencies)",
        "Reads [bearings.*] and [spindle] (speed_rpm, preload_n, ...). Writes\n"
        "<out>/operating_point.json (per bearing: frequencies in Hz, angles in degrees, loads\n"
        "in N, deflections in um).",
        f"bearingjax operating-point {_EXAMPLE}\n  bearingjax operating-point {_EXAMPLE} "
        "--speed-rpm 5000 --out results",
    ),
    "modes": (
        cmd_modes,
        "natural frequencies about the preloaded operating point (and a Campbell diagram)",
        "Reads [bearings.*], [rotor], [spindle]. Writes <out>/modes.json; with --campbell also\n"
        "campbell.json, campbell.csv (speed_rpm and one column per mode, Hz) and campbell.png.",
        f"bearingjax modes {_EXAMPLE}\n  bearingjax modes {_EXAMPLE} --campbell 2000:12000:6",
    ),
    "simulate": (
        cmd_simulate,
        "time simulation excited by the waviness; spectra and labelled peaks",
        "Reads the spindle, [[waviness]], [[oversize]] and [simulation] (duration_s,\n"
        "transient_s, sample_rate_hz, solver, rtol, atol, channels). Writes to <out>:\n"
        "signals.npz (time_s and each channel, SI), spectra.csv/.npz (single-sided amplitude,\n"
        "Hann), peaks.json/.csv (frequency, amplitude, level dB, label of the Table 3-5\n"
        "family), spectrum_<channel>.png and summary.json (steps, wall time).\n"
        "Channels: x y z theta_x theta_y (rotor displacements, m/rad) and Fx[k] Fy[k] Fz[k]\n"
        "Mx[k] My[k] (loads of bearing k on the rotor, N / N m).",
        f"bearingjax simulate {_EXAMPLE} --duration 0.05\n  bearingjax simulate {_EXAMPLE} "
        "--channels Fz[0],x --out results --no-plots",
    ),
    "identify": (
        cmd_identify,
        "identify waviness amplitudes/phases from a measured spectrum",
        "Reads the spindle, the waviness as template (known values and the orders of the\n"
        "unknowns), [identification] (measured = CSV/NPZ spectrum, or a [measured] table for\n"
        "UFF58/WAV/TDMS/CSV signals; [[identification.unknowns]] with initial_um/initial_deg).\n"
        "Writes identification.json (values in SI with standard errors), fitted_spectrum.npz,\n"
        "identification.png. Exit 1 if the fit does not converge.",
        "bearingjax identify study.toml",
    ),
    "export-ross": (
        cmd_export_ross,
        "linearised bearing coefficients over speed, and ROSS bearing elements",
        "Reads the spindle. Writes bearing_coefficients.json/.npz (speeds, the full 5x5\n"
        "stiffness and damping of each bearing about its own centre) and, if ross-rotordynamics\n"
        "is installed, ross_bearing_<k>.toml (ross.BearingElement.load). ROSS bearing elements\n"
        "have no tilt stiffness: the moment rows are dropped. ROSS extrapolates outside the\n"
        "speed table: cover every speed you will analyse.",
        f"bearingjax export-ross {_EXAMPLE} --speeds-rpm 0:15000:16",
    ),
    "monte-carlo": (
        cmd_monte_carlo,
        "Monte Carlo over random waviness: band levels, percentiles, exceedance",
        "Reads [monte_carlo] (samples, seed, chunk_size, workers, damping_ratio, store,\n"
        "limits, [[monte_carlo.laws]], [[monte_carlo.oversize]]) and the record from\n"
        "[simulation] (duration_s, transient_s, sample_rate_hz). Writes monte_carlo_table.npz\n"
        "(one row per sample: band levels, line amplitudes, smallest contact load, result\n"
        "code), monte_carlo_summary.json (P50/P90/P99 with intervals, exceedance of the\n"
        "limits, failures) and monte_carlo_levels.png. The store (one .npz per chunk and a\n"
        "manifest) makes a killed run resume where it stopped, bit-identical.",
        "bearingjax monte-carlo examples/monte_carlo_tolerance.toml --samples 16",
    ),
}


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    p = argparse.ArgumentParser(
        prog="bearingjax",
        description="Vibration of a rigid rotor on wavy ball bearings (Jang & Jeong 2004), from "
        "a TOML study file. Every command reads CONFIG, writes its results atomically into the "
        "output folder ([output] folder, default <config folder>/out; --out overrides) and "
        "prints a short summary. Exit codes: 0 ok, 1 the physics failed (a solve did not "
        "converge), 2 bad input.",
        epilog=f"example:\n  bearingjax simulate {_EXAMPLE} --duration 0.02\n"
        "  bearingjax <command> --help",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--version", action="version", version=f"bearingjax {__version__}")
    sub = p.add_subparsers(dest="command", metavar="command")
    for name, (fn, short, desc, example) in _COMMANDS.items():
        sp = sub.add_parser(
            name,
            help=short,
            description=f"{short}.\n\n{desc}",
            epilog=f"example:\n  {example}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        sp.set_defaults(func=fn)
        sp.add_argument("config", help="study file (TOML), e.g. " + _EXAMPLE)
        sp.add_argument("--out", help="output folder (overrides [output] folder)")
        sp.add_argument(
            "--no-cache",
            action="store_true",
            help="do not use the persistent compilation cache "
            "($BEARINGJAX_CACHE_DIR or ~/.cache/bearingjax/jax)",
        )
        sp.add_argument("-q", "--quiet", action="store_true", help="print nothing on success")
        if name in (
            "operating-point",
            "modes",
            "simulate",
            "identify",
            "export-ross",
            "monte-carlo",
        ):
            sp.add_argument(
                "--speed-rpm",
                type=float,
                help="rotor speed (rev/min), overrides [spindle] speed_rpm",
            )
        if name == "modes":
            sp.add_argument(
                "--campbell", metavar="GRID", help="speed grid (rpm) 'start:stop:count' or 'a,b,c'"
            )
        if name in ("simulate", "monte-carlo"):
            sp.add_argument("--duration", type=float, help="kept simulated time (s)")
            sp.add_argument("--transient", type=float, help="discarded time first (s)")
            sp.add_argument("--sample-rate", type=float, help="output sample rate (Hz)")
            sp.add_argument("--solver", help="dopri8 (default), tsit5, dopri5, rkf45")
        if name == "simulate":
            sp.add_argument("--channels", help="comma list, e.g. Fz[0],Fx[0],x")
        if name == "monte-carlo":
            sp.add_argument(
                "--samples", type=int, help="number of samples (overrides [monte_carlo])"
            )
        if name in ("monte-carlo", "identify"):
            sp.add_argument(
                "--method",
                choices=("time", "spectral", "linear"),
                help="forward model: the time solve, the spectral engine or the first-order "
                "lines (overrides the study file's method)",
            )
        if name == "export-ross":
            sp.add_argument(
                "--speeds-rpm",
                metavar="GRID",
                help="speed table (rpm) 'start:stop:count' or 'a,b,c' (default "
                "0 to 1.5x the spindle speed, 16 points)",
            )
            sp.add_argument(
                "--no-ross",
                action="store_true",
                help="write the coefficients only (no ROSS elements)",
            )
        if name in ("modes", "simulate", "identify", "monte-carlo"):
            sp.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def main(argv=None) -> int:
    """Entry point of the `bearingjax` console script. **Returns:** the exit code."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_INPUT
    ctx = _Ctx(args)
    from . import SolverError as _PublicSolverError
    from ._results import SolverError as _SolverError

    SolverError = (_PublicSolverError, _SolverError)

    try:
        if not args.no_cache:
            ctx.cache = enable_compilation_cache()
        return args.func(ctx)
    except SolverError as e:
        print(f"bearingjax {args.command}: failed: {e}", file=sys.stderr)
        return EXIT_PHYSICS
    except (ValueError, FileNotFoundError, IsADirectoryError, PermissionError) as e:
        print(f"bearingjax {args.command}: error: {e}", file=sys.stderr)
        return EXIT_INPUT
    except RuntimeError as e:  # eqx.error_if under jit (a failed solve inside a program)
        msg = str(e).strip().splitlines()
        print(
            f"bearingjax {args.command}: failed: {msg[0] if msg else type(e).__name__}",
            file=sys.stderr,
        )
        return EXIT_PHYSICS


if __name__ == "__main__":
    sys.exit(main())
