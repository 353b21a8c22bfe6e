"""Study files: the spindle's external loads and housing bodies (`[[spindle.load]]`,
`[[spindle.housing]]`; the schema is in `_study.py`)."""

import math

from ._study import (
    ConfigError,
    _build,
    _check_keys,
    _choice,
    _num,
    _num_list,
    _require_keys,
    _where,
)

_LOAD_KEYS = {
    "point": ("kind", "force_n", "station_mm", "moment_nm"),
    "unbalance": ("kind", "mass_eccentricity_g_mm", "station_mm", "phase_deg"),
    "gravity": ("kind", "direction", "g_m_s2"),
}
_HOUSING_KEYS = {
    "mass_kg": "mass",
    "radial_stiffness_n_per_m": "radial_stiffness",
    "axial_stiffness_n_per_m": "axial_stiffness",
    "radial_damping_n_s_per_m": "radial_damping",
    "axial_damping_n_s_per_m": "axial_damping",
}
_HOUSING_FREQUENCY_KEYS = ("radial_hz", "axial_hz", "damping_ratio")


def housings_from(src, entries, n_bearings) -> tuple:
    """`[[spindle.housing]]` tables -> one Housing (or None) per bearing (SI)."""
    from ._housing import Housing

    if not isinstance(entries, list):
        raise ConfigError(f"{src}: spindle.housing must be an array of tables [[spindle.housing]]")
    out = [None] * n_bearings
    for i, d in enumerate(entries):
        table = f"spindle.housing #{i + 1}"
        _check_keys(src, table, d, ["bearing", *_HOUSING_KEYS, *_HOUSING_FREQUENCY_KEYS])
        _require_keys(src, table, d, ["bearing", "mass_kg"])
        b = _num(src, table, "bearing", d["bearing"], integer=True)
        if not 0 <= b < n_bearings or out[b] is not None:
            raise ConfigError(
                f"{_where(src, table)} bearing: {b} is not a bearing index (0..{n_bearings - 1})"
                " or has a housing already"
            )
        freq = [k for k in _HOUSING_FREQUENCY_KEYS if k in d]
        springs = [k for k in _HOUSING_KEYS if k in d and k != "mass_kg"]
        if freq and springs:
            raise ConfigError(
                f"{_where(src, table)}: give stiffness and damping ({', '.join(springs)}) or "
                f"frequencies ({', '.join(freq)}), not both"
            )
        v = {k: float(_num(src, table, k, x)) for k, x in d.items() if k != "bearing"}
        if freq:
            _require_keys(src, table, d, ["radial_hz", "axial_hz"])
            ctor = lambda v=v: Housing.from_frequencies(  # noqa: E731
                v["mass_kg"], v["radial_hz"], v["axial_hz"], v.get("damping_ratio", 0.02)
            )
            keymap = {"mass_kg": ("mass", 1), **{k: (k, 1) for k in _HOUSING_FREQUENCY_KEYS}}
        else:
            _require_keys(src, table, d, ["radial_stiffness_n_per_m", "axial_stiffness_n_per_m"])
            ctor = lambda v=v: Housing(**{_HOUSING_KEYS[k]: x for k, x in v.items()})  # noqa: E731
            keymap = {k: (f"Housing.{f}", 1) for k, f in _HOUSING_KEYS.items()}
        out[b] = _build(src, table, keymap, ctor, d)
    return tuple(out)


def loads_from(src, entries, rotor) -> tuple:
    """`[[spindle.load]]` tables -> PointLoad / Unbalance (SI)."""
    from ._loads import PointLoad, Unbalance, gravity

    if not isinstance(entries, list):
        raise ConfigError(f"{src}: spindle.load must be an array of tables [[spindle.load]]")
    out = []
    for i, d in enumerate(entries):
        table = f"spindle.load #{i + 1}"
        if not isinstance(d, dict):
            raise ConfigError(f"{_where(src, table)} must be a table")
        kind = _choice(src, table, "kind", d.get("kind", "point"), list(_LOAD_KEYS))
        _check_keys(src, table, d, _LOAD_KEYS[kind])
        station = float(_num(src, table, "station_mm", d.get("station_mm", 0.0))) * 1e-3
        if kind == "point":
            _require_keys(src, table, d, ["force_n"])
            force = _num_list(src, table, "force_n", d["force_n"])
            moment = _num_list(src, table, "moment_nm", d.get("moment_nm", [0.0, 0.0]))
            ctor = lambda: PointLoad(force, station, moment)  # noqa: E731
            keymap = {
                "force_n": ("PointLoad.force", 1),
                "station_mm": ("PointLoad.station", 1),
                "moment_nm": ("PointLoad.moment", 1),
            }
        elif kind == "unbalance":
            _require_keys(src, table, d, ["mass_eccentricity_g_mm"])
            me = float(_num(src, table, "mass_eccentricity_g_mm", d["mass_eccentricity_g_mm"]))
            phase = math.radians(float(_num(src, table, "phase_deg", d.get("phase_deg", 0.0))))
            ctor = lambda: Unbalance(me / 1e6, station, phase)  # noqa: E731
            keymap = {"mass_eccentricity_g_mm": ("Unbalance.mass_eccentricity", 1)}
        else:
            direction = _num_list(src, table, "direction", d.get("direction", [0.0, -1.0, 0.0]))
            g = float(_num(src, table, "g_m_s2", d.get("g_m_s2", 9.80665)))
            ctor = lambda: gravity(rotor, direction, g)  # noqa: E731
            keymap = {"direction": ("direction", 1), "g_m_s2": ("g", 1)}
        out.append(_build(src, table, keymap, ctor, d))
    return tuple(out)
