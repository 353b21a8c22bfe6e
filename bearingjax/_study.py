"""Configuration files (TOML): what a study needs, with units in the key names, converted to SI
at the edge and built by the library's own constructors.

Schema (every table and key optional unless noted; `examples/*.toml` are complete files):

    [bearings.<name>]            # one or more bearing types (required)
    n_balls, ball_diameter_mm, pitch_diameter_mm, inner_groove_radius_mm,
    outer_groove_radius_mm, diametral_clearance_mm,
    race_control ("outer", the paper's and the default, or "inner")
    [bearings.<name>.material]   # default bearing steel
    youngs_modulus_gpa, poisson_ratio, density_kg_m3

    [rotor]                      # required
    mass_kg, transverse_inertia_kg_m2, polar_inertia_kg_m2

    [spindle]                    # required
    bearings = ["<name>", ...]   # one per support (default: the only type, at every position)
    positions_mm = [-40.0, 40.0] # from the mass centre
    arrangement = "face_to_face" # or contact_signs = [-1, 1]
    speed_rpm, preload_n, rotating ("inner"/"outer"), preload_mode ("force"/"position"),
    centrifugal, gyroscopic (booleans), contact_loss ("refuse"/"allow": unloaded balls)
    [[spindle.load]]             # external loads on the rotor, any number
    kind = "point"               # force_n = [Fx, Fy, Fz], station_mm = 0, moment_nm = [Mx, My]
    kind = "unbalance"           # mass_eccentricity_g_mm, station_mm, phase_deg (1x)
    kind = "gravity"             # the rotor's weight: direction = [0, -1, 0], g_m_s2 = 9.80665
    [[spindle.housing]]          # the body a bearing's outer ring sits in (default: fixed)
    bearing = 0, mass_kg, radial_stiffness_n_per_m, axial_stiffness_n_per_m,
    radial_damping_n_s_per_m, axial_damping_n_s_per_m   # or, instead of the four:
    radial_hz, axial_hz, damping_ratio = 0.02           #   Housing.from_frequencies

    [[waviness]]                 # one table per bearing and component
    bearing = 0                  # index into spindle.bearings
    component = "inner_radial"   # inner_radial, outer_radial, inner_axial, outer_axial, balls
    orders = [16]
    amplitude_um = [1.0]         # races: one per order; balls: one per order (all balls) or
                                 #   one row per ball
    phase_deg = [0.0]            # races: one per order; balls: "random" (with seed),
                                 #   "identical", or one row per ball
    seed = 0                     # balls with phase_deg = "random"
    balls = [0, 3]               # balls: only these balls are wavy (default all)

    [[oversize]]
    bearing = 0
    oversize_um = [...]          # one per ball

    [simulation]
    duration_s, transient_s, sample_rate_hz, solver, rtol, atol, numerical_damping_s,
    channels = ["Fz[0]", ...]    # channels for spectra and peak tables

    [identification]
    measured = "file.csv"        # path relative to this file; or a [measured] table (below)
    transient_s, optimiser, steps, starts, seed, band_bins, method,
    misfit ("likelihood", default where a noise floor can be estimated; "log", "linear"),
    model_error = 0.01           # the model's relative error on a line (likelihood)
    damping_ratio = 0.02         # modal damping of the model (default: numerical only)
    [identification.exclude]     # lines the model lacks, left out of the fit
    shaft_orders = [1, 2], mains_hz = 50, mains_harmonics = 10, frequencies_hz = [...],
    width_bins = 2, detect = true
    [identification.nuisance]    # fitted beside the unknowns (method "spectral"/"linear")
    speed = 0.01                 # relative standard deviation of the shaft speed's prior
    gains = 0.1                  # of every channel's gain; or {"<channel>" = 0.1, ...}
    search = 3                   # the speed search's half-width, in standard deviations
    damping = 0.5                # of a factor on the damping matrix
    preload = 0.2                # of a factor on the preload
    [identification.posterior]   # NUTS after the fit (method "spectral"; BlackJAX extra)
    draws = 500, warmup = 300, chains = 4, seed = 0, adjust = true
    [[identification.unknowns]]
    bearing, component, order, kind ("amplitude"/"phase"), ball, initial_um / initial_deg

    [measured]                   # a measured-data file (see bearingjax.read_measured)
    file, format, sample_rate_hz, highpass_hz, channels = {"<file channel>" = "<model>"} or
    [measured.channels."<file channel>"] model, quantity, unit, calibration

    [output]
    folder = "out"               # relative to this file

    [monte_carlo]                # a tolerance study (bearingjax monte-carlo; bj.monte_carlo)
    samples = 64, seed = 0, chunk_size = 8, workers = 1, damping_ratio = 0.02 (modal),
    store = "mc_store"           # relative to this file (default <output>/store); resumable
    limits = {"b0.velocity_radial.high" = 5e-5}   # SI limits of summary columns (m/s, N)
    [[monte_carlo.laws]]         # one per bearing ("all" or an index) and component
    bearing = "all", component = "inner_radial" (or outer_radial, inner_axial, outer_axial,
    balls), orders = [2, 3, 4] or order_range = [2, 40], law = "rayleigh" (fixed, uniform,
    lognormal), scale_um = 0.05 (one or one per order), spread = 0.5 (lognormal), or
    power_law_exponent = 1.0 with total_rms_um = 0.05 instead of scale_um
    [[monte_carlo.oversize]]     bearing = "all", std_um = 0.1

Unknown keys are refused with the closest valid name; a bad value gets the constructor's message
with the file, the table and the key.
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._ball import RACE_CONTROLS
from ._geometry import BallBearing, Material
from ._rotor import ARRANGEMENTS, Rotor, Spindle
from ._waviness import COMPONENTS, BallWaviness, RaceWaviness, Waviness

_BEARING_KEYS = {
    "n_balls": ("n_balls", 1.0),
    "ball_diameter_mm": ("ball_diameter", 1e-3),
    "pitch_diameter_mm": ("pitch_diameter", 1e-3),
    "inner_groove_radius_mm": ("inner_groove_radius", 1e-3),
    "outer_groove_radius_mm": ("outer_groove_radius", 1e-3),
    "diametral_clearance_mm": ("diametral_clearance", 1e-3),
}
_MATERIAL_KEYS = {
    "youngs_modulus_gpa": ("youngs_modulus", 1e9),
    "poisson_ratio": ("poisson_ratio", 1.0),
    "density_kg_m3": ("density", 1.0),
}
_ROTOR_KEYS = {
    "mass_kg": ("mass", 1.0),
    "transverse_inertia_kg_m2": ("transverse_inertia", 1.0),
    "polar_inertia_kg_m2": ("polar_inertia", 1.0),
}
_SPINDLE_KEYS = (
    "bearings",
    "positions_mm",
    "arrangement",
    "contact_signs",
    "speed_rpm",
    "preload_n",
    "rotating",
    "preload_mode",
    "centrifugal",
    "gyroscopic",
    "contact_loss",
    "load",
    "housing",
)

_WAVINESS_KEYS = ("bearing", "component", "orders", "amplitude_um", "phase_deg", "seed", "balls")
_OVERSIZE_KEYS = ("bearing", "oversize_um")
SIMULATION_KEYS = {
    "duration_s": "duration",
    "transient_s": "transient",
    "sample_rate_hz": "sample_rate",
    "solver": "solver",
    "rtol": "rtol",
    "atol": "atol",
    "numerical_damping_s": "numerical_damping",
    "channels": "channels",
}
IDENTIFICATION_KEYS = {
    "measured": "measured",
    "transient_s": "transient",
    "optimiser": "optimiser",
    "steps": "steps",
    "starts": "starts",
    "seed": "seed",
    "band_bins": "band_bins",
    "amplitude": "amplitude",
    "misfit": "misfit",
    "method": "method",
    "exclude": "exclude",
    "nuisance": "nuisance",
    "unknowns": "unknowns",
    "model_error": "model_error",
    "damping_ratio": "damping_ratio",
    "posterior": "posterior",
}
MEASURED_KEYS = (
    "file",
    "format",
    "sample_rate_hz",
    "highpass_hz",
    "channels",
    "clip_run",
    "full_scale",
    "spectrum",
    "segment_s",
    "overlap",
)
_TOP = (
    "bearings",
    "rotor",
    "spindle",
    "waviness",
    "oversize",
    "simulation",
    "identification",
    "measured",
    "output",
    "monte_carlo",
    "title",
)


class ConfigError(ValueError):
    """A configuration file that cannot be read: the message names the file, table and key."""


@dataclass
class Study:
    """What a configuration file describes.

    - `spindle`: [`bearingjax.Spindle`][] (SI).
    - `waviness`: tuple with one [`bearingjax.Waviness`][] per bearing.
    - `simulation`: keywords of [`bearingjax.simulate`][] (SI: `duration`, `transient`,
      `sample_rate`, `solver`, `rtol`, `atol`) plus `numerical_damping` (of
      [`bearingjax.prepare`][]) and `channels` (list of channel names).
    - `identification`: dict (`unknowns`: list of `(Unknown, initial value in SI)`; other
      keywords of [`bearingjax.identify`][]; `measured`: absolute path or None).
    - `measured`: dict of the `[measured]` table (paths absolute) or None.
    - `output`: absolute output folder (default `<config folder>/out`).
    - `path`: the file read (None when built in Python); `title`.
    - `monte_carlo`: dict of the `[monte_carlo]` table (`distribution`: a tuple of
      [`bearingjax.WavinessDistribution`][]/None per bearing; `samples`, `seed`,
      `chunk_size`, `workers`, `damping_ratio`, `store` (absolute, or None for
      `<output>/store`), `limits`) or None.
    """

    spindle: Spindle
    waviness: tuple
    simulation: dict = field(default_factory=dict)
    identification: dict | None = None
    measured: dict | None = None
    output: Path | None = None
    path: Path | None = None
    title: str = ""
    monte_carlo: dict | None = None


# ---- reading ------------------------------------------------------------------------------------


def _where(src, table):
    return f"{src}: [{table}]"


def _check_keys(src, table, d, allowed):
    if not isinstance(d, dict):
        raise ConfigError(f"{_where(src, table)} must be a table, got {type(d).__name__}")
    for k in d:
        if k not in allowed:
            close = difflib.get_close_matches(k, list(allowed), n=1, cutoff=0.5)
            hint = f"; did you mean {close[0]!r}?" if close else ""
            raise ConfigError(
                f"{_where(src, table)}: unknown key {k!r}{hint} (valid: {', '.join(allowed)})"
            )


def _require_keys(src, table, d, keys):
    missing = [k for k in keys if k not in d]
    if missing:
        raise ConfigError(f"{_where(src, table)}: missing key(s) {', '.join(missing)}")


def _num(src, table, key, v, integer=False):
    ok = isinstance(v, int) if integer else isinstance(v, (int, float))
    if isinstance(v, bool) or not ok:
        want = "an integer" if integer else "a number"
        raise ConfigError(f"{_where(src, table)} {key}: expected {want}, got {v!r}")
    return v


def _num_list(src, table, key, v, integer=False):
    if not isinstance(v, list):
        raise ConfigError(f"{_where(src, table)} {key}: expected a list, got {v!r}")
    return [_num(src, table, key, x, integer) for x in v]


def _choice(src, table, key, v, choices):
    if v not in choices:
        close = difflib.get_close_matches(str(v), list(choices), n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise ConfigError(
            f"{_where(src, table)} {key}: {v!r} is not one of {', '.join(choices)}{hint}"
        )
    return v


def _build(src, table, keymap, ctor, values):
    """Call `ctor` and re-raise its ValueError with the file, table and (if it can be told
    from the message) the key."""
    try:
        return ctor()
    except ConfigError:
        raise
    except ValueError as e:
        msg = str(e)
        key = next((k for k, (f, _) in keymap.items() if msg.startswith(f) and k in values), None)
        where = f"{_where(src, table)} {key}" if key else _where(src, table)
        raise ConfigError(f"{where}: {msg}") from e


def _bearing_from(src, name, d):
    table = f"bearings.{name}"
    _check_keys(src, table, d, list(_BEARING_KEYS) + ["material", "race_control"])
    _require_keys(src, table, d, list(_BEARING_KEYS))
    kw = {}
    for k, (f, s) in _BEARING_KEYS.items():
        v = _num(src, table, k, d[k], integer=(k == "n_balls"))
        kw[f] = v if k == "n_balls" else float(v) * s
    if "race_control" in d:
        kw["race_control"] = _choice(src, table, "race_control", d["race_control"], RACE_CONTROLS)
    mat = d.get("material", {})
    _check_keys(src, f"{table}.material", mat, list(_MATERIAL_KEYS))
    mkw = {
        f: float(_num(src, f"{table}.material", k, mat[k])) * s
        for k, (f, s) in _MATERIAL_KEYS.items()
        if k in mat
    }
    material = _build(src, f"{table}.material", _MATERIAL_KEYS, lambda: Material(**mkw), mat)
    return _build(src, table, _BEARING_KEYS, lambda: BallBearing(material=material, **kw), d)


def _spindle_from(src, data):
    if "bearings" not in data or not data["bearings"]:
        raise ConfigError(f"{src}: no [bearings.<name>] table (at least one bearing type needed)")
    types = data["bearings"]
    if not isinstance(types, dict):
        raise ConfigError(f"{src}: [bearings] must hold named tables [bearings.<name>]")
    built = {n: _bearing_from(src, n, d) for n, d in types.items()}
    if "rotor" not in data:
        raise ConfigError(f"{src}: missing table [rotor]")
    r = data["rotor"]
    _check_keys(src, "rotor", r, list(_ROTOR_KEYS))
    _require_keys(src, "rotor", r, list(_ROTOR_KEYS))
    rkw = {f: float(_num(src, "rotor", k, r[k])) * s for k, (f, s) in _ROTOR_KEYS.items()}
    rotor = _build(src, "rotor", _ROTOR_KEYS, lambda: Rotor(**rkw), r)
    if "spindle" not in data:
        raise ConfigError(f"{src}: missing table [spindle]")
    s = data["spindle"]
    _check_keys(src, "spindle", s, _SPINDLE_KEYS)
    _require_keys(src, "spindle", s, ["positions_mm", "speed_rpm", "preload_n"])
    pos = _num_list(src, "spindle", "positions_mm", s["positions_mm"])
    names = s.get("bearings")
    if names is None:
        if len(built) != 1:
            raise ConfigError(
                f"{_where(src, 'spindle')} bearings: several bearing types "
                f"({', '.join(built)}); list one per position"
            )
        names = [next(iter(built))] * len(pos)
    if not isinstance(names, list):
        raise ConfigError(f"{_where(src, 'spindle')} bearings: expected a list of names")
    for n in names:
        _choice(src, "spindle", "bearings", n, list(built))
    if "arrangement" in s and "contact_signs" in s:
        raise ConfigError(f"{_where(src, 'spindle')}: give arrangement or contact_signs, not both")
    if "contact_signs" in s:
        signs = _num_list(src, "spindle", "contact_signs", s["contact_signs"])
    else:
        arr = _choice(
            src, "spindle", "arrangement", s.get("arrangement", "face_to_face"), list(ARRANGEMENTS)
        )
        if len(pos) != 2:
            raise ConfigError(
                f"{_where(src, 'spindle')} arrangement: names a pair of bearings; "
                f"with {len(pos)} positions give contact_signs"
            )
        signs = ARRANGEMENTS[arr]
        if s.get("arrangement") is not None and pos[0] > pos[1]:
            signs = signs[::-1]
    kw = {}
    for k in ("centrifugal", "gyroscopic"):
        if k in s:
            if not isinstance(s[k], bool):
                raise ConfigError(f"{_where(src, 'spindle')} {k}: expected true or false")
            kw[k] = s[k]
    for k, ch in (
        ("rotating", ("inner", "outer")),
        ("preload_mode", ("force", "position")),
        ("contact_loss", ("refuse", "allow")),
    ):
        if k in s:
            kw[k] = _choice(src, "spindle", k, s[k], ch)
    if "load" in s or "housing" in s:
        from ._study_loads import housings_from, loads_from  # built on this module's checks

        if "load" in s:
            kw["loads"] = loads_from(src, s["load"], rotor)
        if "housing" in s:
            kw["housings"] = housings_from(src, s["housing"], len(names))
    speed = float(_num(src, "spindle", "speed_rpm", s["speed_rpm"])) * 2.0 * math.pi / 60.0
    preload = float(_num(src, "spindle", "preload_n", s["preload_n"]))
    keymap = {
        "speed_rpm": ("speed", 1),
        "preload_n": ("preload", 1),
        "positions_mm": ("positions", 1),
        "contact_signs": ("contact_signs", 1),
        "bearings": ("bearings", 1),
    }
    return _build(
        src,
        "spindle",
        keymap,
        lambda: Spindle(
            rotor=rotor,
            bearings=tuple(built[n] for n in names),
            positions=tuple(p * 1e-3 for p in pos),
            contact_signs=tuple(signs),
            speed=speed,
            preload=preload,
            **kw,
        ),
        s,
    )


def _waviness_from(src, data, spindle):
    nb = len(spindle.bearings)
    parts = [dict() for _ in range(nb)]
    over = [None] * nb
    entries = data.get("waviness", [])
    if not isinstance(entries, list):
        raise ConfigError(f"{src}: waviness must be an array of tables [[waviness]]")
    for i, w in enumerate(entries):
        table = f"waviness #{i + 1}"
        _check_keys(src, table, w, _WAVINESS_KEYS)
        _require_keys(src, table, w, ["bearing", "component", "orders", "amplitude_um"])
        b = _num(src, table, "bearing", w["bearing"], integer=True)
        if not 0 <= b < nb:
            raise ConfigError(
                f"{_where(src, table)} bearing: {b} is not a bearing index (0..{nb - 1})"
            )
        comp = _choice(src, table, "component", w["component"], COMPONENTS)
        if comp in parts[b]:
            raise ConfigError(
                f"{_where(src, table)}: bearing {b} {comp} given twice; list all "
                "its orders in one table"
            )
        orders = tuple(_num_list(src, table, "orders", w["orders"], integer=True))
        z = spindle.bearings[b].n_balls
        if comp != "balls":
            for k in ("seed", "balls"):
                if k in w:
                    raise ConfigError(f"{_where(src, table)} {k}: only for component 'balls'")
            amp = np.asarray(_num_list(src, table, "amplitude_um", w["amplitude_um"])) * 1e-6
            ph = np.radians(
                _num_list(src, table, "phase_deg", w.get("phase_deg", [0.0] * len(orders)))
            )
            parts[b][comp] = _build(
                src,
                table,
                {"amplitude_um": ("amplitudes", 1), "orders": ("waviness orders", 1)},
                lambda: RaceWaviness(orders, amp, ph),
                w,
            )
        else:
            parts[b][comp] = _build(
                src,
                table,
                {"amplitude_um": ("ball waviness amp", 1), "orders": ("ball waviness orders", 1)},
                lambda: _balls_from(src, table, w, orders, z),
                w,
            )
    for i, o in enumerate(data.get("oversize", [])):
        table = f"oversize #{i + 1}"
        _check_keys(src, table, o, _OVERSIZE_KEYS)
        _require_keys(src, table, o, list(_OVERSIZE_KEYS))
        b = _num(src, table, "bearing", o["bearing"], integer=True)
        if not 0 <= b < nb:
            raise ConfigError(f"{_where(src, table)} bearing: {b} is not a bearing index")
        v = _num_list(src, table, "oversize_um", o["oversize_um"])
        if len(v) != spindle.bearings[b].n_balls:
            raise ConfigError(
                f"{_where(src, table)} oversize_um: {len(v)} values for "
                f"{spindle.bearings[b].n_balls} balls"
            )
        over[b] = np.asarray(v) * 1e-6
    return tuple(
        Waviness(spindle.bearings[k].n_balls, oversize=over[k], **parts[k]) for k in range(nb)
    )


def _balls_from(src, table, w, orders, z):
    amp = w["amplitude_um"]
    ph = w.get("phase_deg", "random")
    n = len(orders)
    a = np.asarray(amp, float) * 1e-6
    if a.ndim == 1:
        if a.shape != (n,):
            raise ConfigError(f"{_where(src, table)} amplitude_um: {a.size} values for {n} orders")
        a = np.broadcast_to(a, (z, n)).copy()
    if a.shape != (z, n):
        raise ConfigError(
            f"{_where(src, table)} amplitude_um: shape {a.shape}, need ({n},) or "
            f"one row per ball ({z}, {n})"
        )
    if "balls" in w:
        sel = _num_list(src, table, "balls", w["balls"], integer=True)
        bad = [j for j in sel if not 0 <= j < z]
        if bad:
            raise ConfigError(f"{_where(src, table)} balls: {bad} not in 0..{z - 1}")
        mask = np.zeros(z, bool)
        mask[sel] = True
        a = np.where(mask[:, None], a, 0.0)
    if isinstance(ph, str):
        _choice(src, table, "phase_deg", ph, ("random", "identical"))
        if ph == "random":
            seed = _num(src, table, "seed", w.get("seed", 0), integer=True)
            # one draw per order, as BallWaviness.uniform does for one order
            p = (
                np.stack(
                    [
                        BallWaviness.uniform(z, o, 1.0, "random", seed + i).phases[:, 0]
                        for i, o in enumerate(orders)
                    ],
                    axis=1,
                )
                if n
                else np.zeros((z, 0))
            )
        else:
            p = np.zeros((z, n))
    else:
        if "seed" in w:
            raise ConfigError(f'{_where(src, table)} seed: only with phase_deg = "random"')
        p = np.radians(np.asarray(ph, float))
        if p.shape != (z, n):
            raise ConfigError(
                f"{_where(src, table)} phase_deg: shape {p.shape}, need one row "
                f'per ball ({z}, {n}), or "random"/"identical"'
            )
    return BallWaviness(orders, a, p)


def _section(src, data, name, allowed):
    d = data.get(name, {})
    _check_keys(src, name, d, allowed)
    return d


def _si(src, table, d, keymap, skip=()):
    out = {}
    for k, v in d.items():
        if k in skip:
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            out[keymap[k]] = float(v) if isinstance(v, float) or k.endswith(("_s", "_hz")) else v
        else:
            out[keymap[k]] = v
    return out


def parse_config(data: dict, source="<config>", base: Path | None = None) -> Study:
    """Build a [`bearingjax.Study`][] from a parsed TOML document (`data`, a dict). Paths in it are
    relative to `base` (default the current folder). Raises [`bearingjax.ConfigError`][]."""
    src = str(source)
    base = Path.cwd() if base is None else Path(base)
    _check_keys(src, "top level", data, _TOP)
    spindle = _spindle_from(src, data)
    waviness = _waviness_from(src, data, spindle)
    sim = _si(
        src, "simulation", _section(src, data, "simulation", list(SIMULATION_KEYS)), SIMULATION_KEYS
    )
    for k in ("duration", "transient", "sample_rate", "rtol", "atol", "numerical_damping"):
        if k in sim:
            inv = {v: kk for kk, v in SIMULATION_KEYS.items()}
            _num(src, "simulation", inv[k], sim[k])
            sim[k] = float(sim[k])
    measured = None
    if "measured" in data:
        measured = dict(_section(src, data, "measured", MEASURED_KEYS))
        _require_keys(src, "measured", measured, ["file"])
        measured["file"] = str((base / measured["file"]).resolve())
        for k in ("segment_s", "overlap"):  # a Welch spectrum of a long record
            if k in measured:
                _num(src, "measured", k, measured[k])
                measured[k] = float(measured[k])
    ident = None
    if "identification" in data:
        d = _section(src, data, "identification", list(IDENTIFICATION_KEYS))
        ident = _si(src, "identification", d, IDENTIFICATION_KEYS,
                    skip=("unknowns", "exclude", "nuisance", "posterior"))  # fmt: skip
        from . import _study_identify as si

        for k in ("model_error", "damping_ratio"):
            if k in ident:
                ident[k] = float(_num(src, "identification", k, ident[k]))
        if "posterior" in d:
            ident["posterior"] = si._posterior_from(src, d["posterior"])
        if "exclude" in d:
            ident["exclude"] = si._exclusions_from(src, d["exclude"])
        if "nuisance" in d:
            ident["nuisance"] = si._nuisance_from(src, d["nuisance"])
        if "measured" in ident:
            ident["measured"] = str((base / ident["measured"]).resolve())
        ident["unknowns"] = si._unknowns_from(src, d.get("unknowns", []), spindle)
    out = data.get("output", {})
    _check_keys(src, "output", out, ["folder"])
    folder = (base / out.get("folder", "out")).resolve()
    mc = None
    if "monte_carlo" in data:
        from ._study_montecarlo import monte_carlo_from

        mc = monte_carlo_from(src, data["monte_carlo"], spindle, base, folder)
    return Study(
        spindle,
        waviness,
        sim,
        ident,
        measured,
        folder,
        None if source == "<config>" else Path(source).resolve(),
        str(data.get("title", "")),
        mc,
    )


def load_config(path) -> Study:
    """Read a study from a TOML file (schema in the docstring of `bearingjax._study`).

    **Returns:** [`bearingjax.Study`][]. **Raises:** [`bearingjax.ConfigError`][] (a `ValueError`)
    naming the file, table and key for unknown keys (with the closest valid name), missing keys and
    invalid values; `FileNotFoundError`.
    """
    path = Path(path)
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"{path}: not valid TOML: {e}") from e
    return parse_config(data, path, path.parent)
