"""The `[monte_carlo]` table of a study file: a waviness distribution per bearing and the run's
settings (the rest of the schema, and the helpers used here, are in ``_study.py``)."""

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
from ._waviness import COMPONENTS

MONTE_CARLO_KEYS = (
    "method",
    "levels",
    "samples",
    "seed",
    "chunk_size",
    "workers",
    "damping_ratio",
    "store",
    "limits",
    "laws",
    "oversize",
)
_LAW_KEYS = (
    "bearing",
    "component",
    "orders",
    "order_range",
    "law",
    "scale_um",
    "spread",
    "power_law_exponent",
    "total_rms_um",
)
_LAW_COMPONENTS = COMPONENTS


def monte_carlo_from(src, d, spindle, base, folder):
    """The `[monte_carlo]` table: a [`bearingjax.WavinessDistribution`][] per bearing
    and the run's settings."""
    from ._montecarlo.distributions import LAWS, OrderLaw, WavinessDistribution

    _check_keys(src, "monte_carlo", d, MONTE_CARLO_KEYS)
    nb = len(spindle.bearings)

    def bearings_of(table, v):
        if v == "all":
            return list(range(nb))
        b = _num(src, table, "bearing", v, integer=True)
        if not 0 <= b < nb:
            raise ConfigError(f"{_where(src, table)} bearing: {b} is not a bearing index")
        return [b]

    parts = [{} for _ in range(nb)]
    for i, law in enumerate(d.get("laws", [])):
        table = f"monte_carlo.laws #{i + 1}"
        _check_keys(src, table, law, _LAW_KEYS)
        _require_keys(src, table, law, ["component"])
        comp = _choice(src, table, "component", law["component"], _LAW_COMPONENTS)
        if ("orders" in law) == ("order_range" in law):
            raise ConfigError(f"{_where(src, table)}: give orders = [...] or order_range = [a, b]")
        if "orders" in law:
            orders = _num_list(src, table, "orders", law["orders"], integer=True)
        else:
            lo, hi = _num_list(src, table, "order_range", law["order_range"], integer=True)
            orders = list(range(lo, hi + 1))
        kind = _choice(src, table, "law", law.get("law", "rayleigh"), LAWS)
        spread = float(_num(src, table, "spread", law.get("spread", 0.5)))
        if "power_law_exponent" in law:
            if "scale_um" in law or "total_rms_um" not in law:
                raise ConfigError(
                    f"{_where(src, table)}: power_law_exponent goes with "
                    "total_rms_um (and without scale_um)"
                )
            p = float(_num(src, table, "power_law_exponent", law["power_law_exponent"]))
            rms = float(_num(src, table, "total_rms_um", law["total_rms_um"])) * 1e-6
            ctor = lambda: OrderLaw.power_law(orders, p, rms, kind, spread)  # noqa: E731
        else:
            _require_keys(src, table, law, ["scale_um"])
            sc = law["scale_um"]
            sc = (
                _num_list(src, table, "scale_um", sc)
                if isinstance(sc, list)
                else _num(src, table, "scale_um", sc)
            )
            scale = [x * 1e-6 for x in sc] if isinstance(sc, list) else sc * 1e-6
            ctor = lambda: OrderLaw(tuple(orders), kind, scale, spread)  # noqa: E731
        order_law = _build(src, table, {}, ctor, law)
        for b in bearings_of(table, law.get("bearing", "all")):
            if comp in parts[b]:
                raise ConfigError(f"{_where(src, table)}: bearing {b} {comp} given twice")
            parts[b][comp] = order_law
    oversize = [0.0] * nb
    for i, o in enumerate(d.get("oversize", [])):
        table = f"monte_carlo.oversize #{i + 1}"
        _check_keys(src, table, o, ("bearing", "std_um"))
        _require_keys(src, table, o, ["std_um"])
        for b in bearings_of(table, o.get("bearing", "all")):
            oversize[b] = float(_num(src, table, "std_um", o["std_um"])) * 1e-6
    if not any(parts) and not any(oversize):
        raise ConfigError(
            f"{_where(src, 'monte_carlo')}: no [[monte_carlo.laws]] or "
            "[[monte_carlo.oversize]]: nothing is random"
        )
    dist = tuple(
        _build(
            src,
            "monte_carlo",
            {},
            lambda b=b, k=k: WavinessDistribution(b.n_balls, oversize_std=oversize[k], **parts[k]),
            d,
        )
        if parts[k] or oversize[k]
        else None
        for k, b in enumerate(spindle.bearings)
    )
    limits = d.get("limits", {})
    _check_keys(src, "monte_carlo.limits", limits, list(limits))
    method = d.get("method", "time")
    if method not in ("time", "spectral", "linear"):
        raise ConfigError(
            f"{_where(src, 'monte_carlo')} method: {method!r} must be 'time', 'spectral' or "
            "'linear'"
        )
    levels = d.get("levels", "steady")
    if levels not in ("steady", "record"):
        raise ConfigError(
            f"{_where(src, 'monte_carlo')} levels: {levels!r} must be 'steady' (the steady "
            "state's band levels) or 'record' (each record's own)"
        )
    out = {
        "distribution": dist,
        "method": method,
        "levels": levels,
        "samples": _num(src, "monte_carlo", "samples", d.get("samples", 64), integer=True),
        "seed": _num(src, "monte_carlo", "seed", d.get("seed", 0), integer=True),
        "chunk_size": _num(src, "monte_carlo", "chunk_size", d.get("chunk_size", 8), integer=True),
        "workers": _num(src, "monte_carlo", "workers", d.get("workers", 1), integer=True),
        "damping_ratio": float(
            _num(src, "monte_carlo", "damping_ratio", d.get("damping_ratio", 0.02))
        ),
        # Default: <output folder>/store, decided when the run starts (--out moves it too).
        "store": str((base / d["store"]).resolve()) if "store" in d else None,
        "limits": {k: float(_num(src, "monte_carlo.limits", k, v)) for k, v in limits.items()},
    }
    for k in ("samples", "chunk_size", "workers"):
        if out[k] < 1:
            raise ConfigError(f"{_where(src, 'monte_carlo')} {k}: {out[k]} must be >= 1")
    return out
