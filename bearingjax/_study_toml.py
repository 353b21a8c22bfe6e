"""Writing a study file: [`bearingjax.to_toml`][] and [`bearingjax.save_config`][], the inverse of
[`bearingjax.load_config`][] (the schema is in `_study.py`)."""

import math
from pathlib import Path

import numpy as np

from ._io import atomic_write_bytes
from ._rotor import Spindle
from ._study import _BEARING_KEYS, _MATERIAL_KEYS, _ROTOR_KEYS, SIMULATION_KEYS
from ._study_loads import _HOUSING_KEYS
from ._waviness import RACE_COMPONENTS


def _toml_value(v) -> str:
    import json

    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        f = float(v)
        if math.isnan(f):
            return "nan"
        if math.isinf(f):
            return "inf" if f > 0 else "-inf"
        return repr(f)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple, np.ndarray)):
        items = [_toml_value(x) for x in (v.tolist() if isinstance(v, np.ndarray) else v)]
        line = "[" + ", ".join(items) + "]"
        if len(line) <= 90:
            return line
        return "[\n    " + ",\n    ".join(items) + ",\n]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _table(lines, header, d):
    lines.append(f"\n{header}")
    for k, v in d.items():
        key = k if k.replace("_", "").isalnum() else _toml_value(k)
        lines.append(f"{key} = {_toml_value(v)}")


def _same(a, b):
    import jax

    la, ta = jax.tree_util.tree_flatten(a)
    lb, tb = jax.tree_util.tree_flatten(b)
    return ta == tb and all(np.array_equal(np.asarray(x), np.asarray(y)) for x, y in zip(la, lb))


def _f(x):
    return float(np.asarray(x))


def to_toml(spindle: Spindle, waviness=None, simulation=None, output=None, title="") -> str:
    """A configuration file (TOML text) for `spindle` (and `waviness`, `simulation` keywords in
    SI as [`bearingjax.Study`][] holds them, an `output` folder), read back by
    [`bearingjax.load_config`][] into equal objects. Ball waviness is written per ball (explicit
    phases)."""
    lines = [f"# bearingjax configuration{': ' + title if title else ''}"]
    if title:
        lines.append(f"title = {_toml_value(title)}")
    types, names = [], []
    for b in spindle.bearings:
        for i, t in enumerate(types):
            if _same(t, b):
                names.append(f"b{i}")
                break
        else:
            types.append(b)
            names.append(f"b{len(types) - 1}")
    for i, b in enumerate(types):
        d = {"n_balls": b.n_balls}
        d.update(
            {k: _f(getattr(b, f)) / s for k, (f, s) in _BEARING_KEYS.items() if k != "n_balls"}
        )
        d["race_control"] = b.race_control
        _table(lines, f"[bearings.b{i}]", d)
        _table(
            lines,
            f"[bearings.b{i}.material]",
            {k: _f(getattr(b.material, f)) / s for k, (f, s) in _MATERIAL_KEYS.items()},
        )
    _table(
        lines,
        "[rotor]",
        {k: _f(getattr(spindle.rotor, f)) / s for k, (f, s) in _ROTOR_KEYS.items()},
    )
    _table(
        lines,
        "[spindle]",
        {
            "bearings": names,
            "positions_mm": [_f(p) * 1e3 for p in spindle.positions],
            "contact_signs": [int(s) for s in spindle.contact_signs],
            "speed_rpm": _f(spindle.speed) * 60.0 / (2.0 * math.pi),
            "preload_n": _f(spindle.preload),
            "rotating": spindle.rotating,
            "preload_mode": spindle.preload_mode,
            "centrifugal": spindle.centrifugal,
            "gyroscopic": spindle.gyroscopic,
            "contact_loss": spindle.contact_loss,
        },
    )
    for ld in spindle.loads:  # gravity is written as the point load it is
        if hasattr(ld, "mass_eccentricity"):
            values = {
                "kind": "unbalance",
                "mass_eccentricity_g_mm": _f(ld.mass_eccentricity) * 1e6,
                "station_mm": _f(ld.station) * 1e3,
                "phase_deg": math.degrees(_f(ld.phase)),
            }
        else:
            values = {
                "kind": "point",
                "force_n": [float(x) for x in np.asarray(ld.force)],
                "station_mm": _f(ld.station) * 1e3,
                "moment_nm": [float(x) for x in np.asarray(ld.moment)],
            }
        _table(lines, "[[spindle.load]]", values)
    for k, h in enumerate(spindle.housings):
        if h is not None:
            values = {"bearing": k, "mass_kg": _f(h.mass)}
            for key, field in _HOUSING_KEYS.items():
                values[key] = _f(getattr(h, field))
            _table(lines, "[[spindle.housing]]", values)
    for k, w in enumerate(waviness or ()):
        if w is None:
            continue
        for comp in RACE_COMPONENTS:
            r = getattr(w, comp)
            if r.orders:
                _table(
                    lines,
                    "[[waviness]]",
                    {
                        "bearing": k,
                        "component": comp,
                        "orders": list(r.orders),
                        "amplitude_um": [float(a) * 1e6 for a in np.asarray(r.amplitudes)],
                        "phase_deg": [float(p) for p in np.degrees(np.asarray(r.phases))],
                    },
                )
        if w.balls.orders:
            _table(
                lines,
                "[[waviness]]",
                {
                    "bearing": k,
                    "component": "balls",
                    "orders": list(w.balls.orders),
                    "amplitude_um": (np.asarray(w.balls.amplitudes) * 1e6).tolist(),
                    "phase_deg": np.degrees(np.asarray(w.balls.phases)).tolist(),
                },
            )
        ov = np.asarray(w.oversize)
        if np.any(ov != 0):
            _table(lines, "[[oversize]]", {"bearing": k, "oversize_um": (ov * 1e6).tolist()})
    if simulation:
        inv = {v: k for k, v in SIMULATION_KEYS.items()}
        _table(lines, "[simulation]", {inv[k]: v for k, v in simulation.items()})
    if output is not None:
        _table(lines, "[output]", {"folder": str(output)})
    return "\n".join(lines) + "\n"


def save_config(
    path, spindle: Spindle, waviness=None, simulation=None, output=None, title=""
) -> Path:
    """Write [`bearingjax.to_toml`][] to `path` atomically. **Returns:** the path."""
    return atomic_write_bytes(path, to_toml(spindle, waviness, simulation, output, title).encode())
