"""The `[identification]` table's sub-tables of a study file: the lines the model lacks
(`[identification.exclude]`), the nuisances (`[identification.nuisance]`) and the unknowns
(`[[identification.unknowns]]`); the rest of the schema and the helpers are in ``_study.py``."""

import math

from ._study import ConfigError, _check_keys, _choice, _num, _require_keys, _where
from ._waviness import COMPONENTS

EXCLUDE_KEYS = ("shaft_orders", "mains_hz", "mains_harmonics", "frequencies_hz", "width_bins",
                "detect")  # fmt: skip
NUISANCE_KEYS = ("speed", "gains", "search", "damping", "preload")
POSTERIOR_KEYS = ("draws", "warmup", "chains", "seed", "adjust")
_UNKNOWN_KEYS = ("bearing", "component", "order", "kind", "ball", "initial_um", "initial_deg")


def _exclusions_from(src, e):
    """`[identification.exclude]` -> `bearingjax.Exclusions` (refused by name)."""
    from ._identify.noise import Exclusions

    table = "identification.exclude"
    _check_keys(src, table, e, list(EXCLUDE_KEYS))
    try:
        return Exclusions(
            shaft_orders=tuple(e.get("shaft_orders", ())),
            mains=e.get("mains_hz"),
            mains_harmonics=int(e.get("mains_harmonics", 10)),
            frequencies=tuple(e.get("frequencies_hz", ())),
            width_bins=float(e.get("width_bins", 2.0)),
            detect=bool(e.get("detect", True)),
        )
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{_where(src, table)}: {err}") from None


def _nuisance_from(src, e):
    """`[identification.nuisance]` -> `bearingjax.Nuisance` (refused by name)."""
    from ._identify.nuisance import Nuisance

    table = "identification.nuisance"
    if not isinstance(e, dict):
        raise ConfigError(
            f"{_where(src, table)}: must be a table (speed, gains, search, damping, preload)"
        )
    _check_keys(src, table, e, list(NUISANCE_KEYS))
    gains = e.get("gains")
    try:
        return Nuisance(
            speed=e.get("speed"),
            gains=dict(gains) if isinstance(gains, dict) else gains,
            search=e.get("search", 3.0),
            damping=e.get("damping"),
            preload=e.get("preload"),
        )
    except (TypeError, ValueError) as err:
        raise ConfigError(f"{_where(src, table)}: {err}") from None


def _posterior_from(src, e):
    """`[identification.posterior]` -> keywords of `bearingjax.sample_posterior`."""
    table = "identification.posterior"
    if not isinstance(e, dict):
        raise ConfigError(f"{_where(src, table)}: must be a table ({', '.join(POSTERIOR_KEYS)})")
    _check_keys(src, table, e, list(POSTERIOR_KEYS))
    out = {}
    for k, lo in (("draws", 10), ("warmup", 50), ("chains", 1), ("seed", 0)):
        if k in e:
            v = e[k]
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigError(f"{_where(src, table)}: {k} must be an integer >= {lo}, "
                                  f"got {v!r}")  # fmt: skip
            out[k] = v
    if "adjust" in e:
        if not isinstance(e["adjust"], bool):
            raise ConfigError(f"{_where(src, table)}: adjust must be true or false")
        out["adjust"] = e["adjust"]
    return out


def _unknowns_from(src, entries, spindle):
    from ._identify.driver import Unknown

    out = []
    for i, u in enumerate(entries):
        table = f"identification.unknowns #{i + 1}"
        _check_keys(src, table, u, _UNKNOWN_KEYS)
        _require_keys(src, table, u, ["bearing", "component", "order"])
        kind = _choice(src, table, "kind", u.get("kind", "amplitude"), ("amplitude", "phase"))
        b = _num(src, table, "bearing", u["bearing"], integer=True)
        if not 0 <= b < len(spindle.bearings):
            raise ConfigError(f"{_where(src, table)} bearing: {b} is not a bearing index")
        comp = _choice(src, table, "component", u["component"], COMPONENTS)
        ball = u.get("ball")
        unk = Unknown(
            b,
            comp,
            _num(src, table, "order", u["order"], integer=True),
            kind,
            None if ball is None else _num(src, table, "ball", ball, integer=True),
        )
        wrong = "initial_deg" if kind == "amplitude" else "initial_um"
        if wrong in u:
            raise ConfigError(f"{_where(src, table)} {wrong}: not for kind = {kind!r}")
        init = None
        if "initial_um" in u:
            init = float(_num(src, table, "initial_um", u["initial_um"])) * 1e-6
        if "initial_deg" in u:
            init = math.radians(float(_num(src, table, "initial_deg", u["initial_deg"])))
        out.append((unk, init))
    return out
