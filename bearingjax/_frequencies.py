"""Vibration frequency families of wavy bearings (paper Tables 3, 4 and 5).

All frequencies are in the stationary frame, in Hz, from an operating point's shaft frequency
`f`, cage frequency `f_c` and ball spin frequency `f_b`. Tables 3-5 are written for a
rotating inner race and a stationary outer race; for a rotating outer race the same rules are
applied with the race frequencies relative to the cage (`|f_r - f_c|`) and `f` the speed of
the rotating ring, which reduces to the tables for an inner-ring rotation.
"""

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SpectralLine:
    """A predicted line: `frequency` (Hz), `label` as the paper marks it (`"O"`, `"I"`,
    `"B"`, `"C"`, `"I*2"` for a harmonic, `"(i,j)"` for a sideband), `direction`
    (`"axial"` or `"radial"`), `source` (which waviness), and the harmonic/sideband indices."""

    frequency: float
    label: str
    direction: str
    source: str
    harmonic: int = 1
    sideband: int = 0


def _freqs(op):
    f = float(op.shaft_frequency)
    fc = float(op.cage_frequency)
    fb = float(op.ball_spin_frequency)
    fi, fo = float(op.inner_race_frequency), float(op.outer_race_frequency)
    return f, fc, fb, fi, fo


def principal_lines(op, component: str, order: int, harmonics: int = 3) -> list:
    """Principal lines (i = 1) and harmonics (i > 1) of one waviness component (Table 3).

    **Arguments:**

    - `op`: an [`bearingjax.OperatingPoint`][].
    - `component`: `"outer"`, `"inner"` (race waviness), `"ball"` (ball waviness) or
      `"oversize"` (one oversized ball; `order` ignored).
    - `order`: waviness order `l`.
    - `harmonics`: highest `i`.

    **Returns:** list of [`bearingjax.SpectralLine`][]; empty if Table 3 lists no line for this
    order (e.g. outer race `l = 5` with `Z = 16`).
    """
    base = _table3(op, component, order, harmonics)
    # Harmonics (*) from the load-deflection non-linearity multiply the carrier of a line and
    # keep its offset: 2 n f_b +- f_c for ball waviness, n Z(f - f_c) +- f for the inner race.
    f, fc, fb, fi, fo = _freqs(op)
    out = list(base)
    for ln in base:
        if ln.harmonic != 1 or ln.label in ("f",):
            continue
        offsets = {"B": fc, "C": 0.0}
        if ln.label in ("I", "O") and ln.direction == "radial":
            fr = fi if ln.label == "I" else fo
            off = fr
        else:
            off = offsets.get(ln.label, 0.0) if ln.direction == "radial" else 0.0
        if ln.label == "C":
            carrier, sign = ln.frequency, 0.0
        else:
            sign = 0.0 if off == 0.0 else float(np.sign(round(ln.frequency - _carrier(ln, op), 9)))
            carrier = ln.frequency - sign * off
        for n in range(2, harmonics + 1):
            lab = ln.label + f"*{n}"
            out.append(SpectralLine(abs(n * carrier + sign * off), lab, ln.direction, ln.source, n))
    return out


def _carrier(ln, op):
    """Carrier of a principal line: Z|f_r - f_c| for races, 2 i f_b for balls."""
    f, fc, fb, fi, fo = _freqs(op)
    z = op.bearing.n_balls
    if ln.label == "I":
        return round(ln.frequency / (z * abs(fi - fc))) * z * abs(fi - fc)
    if ln.label == "O":
        return round(ln.frequency / (z * abs(fo - fc))) * z * abs(fo - fc) if fo != fc else 0.0
    if ln.label == "B":
        return round(ln.frequency / (2 * fb)) * 2 * fb
    return ln.frequency


def _table3(op, component, order, harmonics):
    f, fc, fb, fi, fo = _freqs(op)
    z = op.bearing.n_balls
    lines = []
    if component in ("outer", "inner"):
        fr = fo if component == "outer" else fi
        tag = "O" if component == "outer" else "I"
        base = abs(fr - fc)
        if component == "inner" and order == 1:
            lines.append(SpectralLine(f, "f", "radial", "inner l=1"))
        for i in range(1, harmonics + 1):
            lab = tag
            if order == i * z:
                lines.append(SpectralLine(i * z * base, lab, "axial", f"{component} l={order}", i))
            elif order in (i * z - 1, i * z + 1):
                sgn = 1 if order == i * z + 1 else -1
                fl = abs(i * z * base + sgn * fr)
                lines.append(SpectralLine(fl, lab, "radial", f"{component} l={order}", i))
    elif component == "ball":
        if order % 2 == 0:
            n = order // 2  # l = 2i gives 2 i f_b (axial) and 2 i f_b +- f_c (radial)
            src = f"ball l={order}"
            lines.append(SpectralLine(2 * n * fb, "B", "axial", src))
            lines.append(SpectralLine(2 * n * fb - fc, "B", "radial", src))
            lines.append(SpectralLine(2 * n * fb + fc, "B", "radial", src))
            # Balls that differ from one another (phases, amplitudes) modulate at the cage
            # frequency, as an oversized ball does.
            lines.append(SpectralLine(fc, "C", "radial", src))
    elif component == "oversize":
        lines.append(SpectralLine(fc, "C", "radial", "oversize"))
    else:
        raise ValueError(
            f"component must be 'outer', 'inner', 'ball' or 'oversize', got {component!r}"
        )
    return lines


def sideband_lines(op, first: tuple, second: tuple, i_max: int = 2, j_max: int = 2) -> list:
    """Sidebands from the interaction of two waviness components (Tables 4 and 5).

    **Arguments:** `first`, `second`: `(component, order)` pairs as in
    [`bearingjax.principal_lines`][] (the order of the pair does not matter). `i_max`, `j_max`:
    ranges of `i` and `j`.

    **Returns:** list of [`bearingjax.SpectralLine`][] labelled `"(i,j)"`; the carrier is `i` times
    the principal line of one component, `j` counts the other's modulation. Lines at or below
    0 Hz are dropped. Both the Table 4 (same direction) and Table 5 (axial x radial) families
    are generated: each carrier of one component modulated by each principal of the other.
    """
    f, fc, fb, fi, fo = _freqs(op)
    z = op.bearing.n_balls

    def carriers(comp, order):
        if comp in ("outer", "inner"):
            fr = fo if comp == "outer" else fi
            base = z * abs(fr - fc)
            out = []
            if order % z == 0:
                out.append(("axial", base, 0.0))
            elif order % z in (1, z - 1):
                out.append(("radial", base, fr))
            return out
        if comp == "ball":
            return [("axial", 2 * fb, 0.0), ("radial", 2 * fb, fc)] if order % 2 == 0 else []
        if comp == "oversize":
            return [("radial", 0.0, fc)]
        raise ValueError(f"unknown component {comp!r}")

    def modulations(comp, order):
        if comp in ("outer", "inner"):
            fr = fo if comp == "outer" else fi
            mods = [z * abs(fr - fc)] if order % z in (0, 1, z - 1) else []
            if comp == "inner" or fr:
                mods.append(f if comp == "inner" else fr)
            return mods
        if comp == "ball":
            return [2 * fb]
        return [fc]

    lines = []
    seen = set()
    for ca, cb in ((first, second), (second, first)):
        for direction, base, offset in carriers(*ca):
            for m in modulations(*cb):
                for i in range(1, i_max + 1):
                    for j in range(1, j_max + 1):
                        for so in (0.0,) if offset == 0 else (-offset, offset):
                            for sj in (-1, 1):
                                # Negative combinations fold to |f| (a real signal's line).
                                fr_ = abs(i * base + so + sj * j * m)
                                key = round(fr_, 6)
                                if fr_ <= 0 or key in seen:
                                    continue
                                seen.add(key)
                                lines.append(
                                    SpectralLine(
                                        fr_,
                                        f"({i},{j})",
                                        direction,
                                        f"{ca[0]} l={ca[1]} x {cb[0]} l={cb[1]}",
                                        i,
                                        j,
                                    )
                                )
    return sorted(lines, key=lambda l: l.frequency)


def table6_lines(op) -> dict:
    """The rows of the paper's Table 6 for one operating point (Hz)."""
    f, fc, fb, _, _ = _freqs(op)
    z = op.bearing.n_balls
    fi = z * (f - fc)
    return {
        "cage f_c": fc,
        "ball spin f_b": fb,
        f"outer l={z - 1} (radial)": z * fc,
        f"outer l={z} (axial)": z * fc,
        f"outer l={z + 1} (radial)": z * fc,
        f"inner l={z - 1} (radial)": fi - f,
        f"inner l={z} (axial)": fi,
        f"inner l={z + 1} (radial)": fi + f,
        "ball l=2, 2f_b - f_c (radial)": 2 * fb - fc,
        "ball l=2, 2f_b (axial)": 2 * fb,
        "ball l=2, 2f_b + f_c (radial)": 2 * fb + fc,
    }


def classic_frequencies(bearing, speed_rpm: float, contact_angle=None) -> dict:
    """Classic rigid-body kinematics (no load, no F_c/M_G): `f_c = f (1 - gamma)/2` and
    `f_b = f d_m/(2D) (1 - gamma^2)` with `gamma = D cos(alpha)/d_m` (Hz). The "prior model"
    column of Table 6 is this at the free contact angle."""
    f = speed_rpm / 60.0
    a = float(bearing.free_contact_angle) if contact_angle is None else contact_angle
    g = float(bearing.ball_diameter) * np.cos(a) / float(bearing.pitch_diameter)
    return {
        "shaft": f,
        "cage": 0.5 * f * (1 - g),
        "ball_spin": 0.5
        * f
        * float(bearing.pitch_diameter)
        / float(bearing.ball_diameter)
        * (1 - g * g),
    }


# ------------------------------------------------------------- lines predicted for a model


@dataclass
class LineSet:
    """Candidate lines for labelling, built by [`bearingjax.candidate_lines`][]."""

    lines: list = field(default_factory=list)

    def nearest(self, frequency: float, tolerance: float):
        """The line nearest `frequency` (Hz) within `tolerance` (Hz), or None. A natural
        frequency (`source == "rotor"`) counts as `tolerance / 2` farther than it is, so a
        forcing line within half the tolerance of it wins; at equal distance a principal line
        wins over a harmonic (lower harmonic first), and both over a sideband."""
        best, err = None, tolerance
        for ln in self.lines:
            d = abs(ln.frequency - frequency)
            # Forcing lines win over natural frequencies within the tolerance; then principal
            # lines, harmonics, sidebands at equal distance.
            if ln.source == "rotor":
                d = d + 0.5 * tolerance
            rank = (0 if ln.sideband == 0 else 1, ln.harmonic)
            if d < err - 1e-9 or (best is not None and abs(d - err) <= 1e-9 and rank < best[1]):
                best, err = (ln, rank), d
        return None if best is None else best[0]


@dataclass(frozen=True)
class LineContext:
    """What the frequency families need: `bearing`-like object with `n_balls`, shaft, cage and
    ball spin frequencies (Hz), and the race frequencies."""

    n_balls: int
    shaft_frequency: float
    cage_frequency: float
    ball_spin_frequency: float
    inner_race_frequency: float
    outer_race_frequency: float

    @property
    def bearing(self):
        return self


def line_contexts(model) -> list:
    """One `LineContext` per bearing of a [`bearingjax.RotorModel`][]."""
    sp = model.spindle
    f = float(sp.speed) / (2 * np.pi)
    out = []
    for b, bm in zip(sp.bearings, model.bearings):
        out.append(
            LineContext(
                b.n_balls,
                f,
                float(bm.cage_speed) / (2 * np.pi),
                float(bm.spin_speed) / (2 * np.pi),
                f if sp.rotating == "inner" else 0.0,
                f if sp.rotating == "outer" else 0.0,
            )
        )
    return out


def candidate_lines(
    model, waviness, harmonics: int = 4, sidebands: int = 2, natural_frequencies=None
) -> LineSet:
    """All lines that Tables 3-5 predict for the given waviness of each bearing, the sidebands
    between every pair of components (within a bearing and across bearings, Section 3.3), the
    shaft frequency, and the rotor's natural frequencies (labelled `"n:<mode>"`)."""
    ctxs = line_contexts(model)
    comps = []
    for k, w in enumerate(waviness or ()):
        if w is None:
            continue
        for comp, order in w.components():
            comps.append((k, comp, order))
    lines = []
    for k, comp, order in comps:
        for ln in principal_lines(ctxs[k], comp, order, harmonics):
            lines.append(
                SpectralLine(
                    ln.frequency,
                    ln.label,
                    ln.direction,
                    f"bearing {k}: {ln.source}",
                    ln.harmonic,
                    0,
                )
            )
    for a in range(len(comps)):
        for b in range(a + 1, len(comps)):
            ka, ca, oa = comps[a]
            kb, cb, ob = comps[b]
            for ln in sideband_lines(ctxs[ka], (ca, oa), (cb, ob), sidebands, sidebands):
                lines.append(
                    SpectralLine(
                        ln.frequency,
                        ln.label,
                        ln.direction,
                        f"bearings {ka},{kb}: {ln.source}",
                        ln.harmonic,
                        ln.sideband,
                    )
                )
    lines.append(SpectralLine(ctxs[0].shaft_frequency, "f", "radial", "shaft", 1, 0))
    for mode in natural_frequencies or ():
        lines.append(SpectralLine(mode.frequency, f"n:{mode.name}", mode.kind, "rotor", 1, 0))
    return LineSet(lines)


def race_lines(z, orders):
    """Static selection: for each order the `m` in (-1, 0, 1) with `l + m = 0 (mod Z)`."""
    sel = []
    for i, order in enumerate(orders):
        for m in (-1, 0, 1):
            if (order + m) % z == 0:
                sel.append((i, order, m))
    return sel


def race_label(comp, order, m, z):
    """Table 3's label and harmonic index `i` (`l + m = i Z`) of a race line."""
    if order + m == 0:  # l = 1: the shaft frequency (inner) or a static load (stationary outer)
        return ("f" if comp == "inner" else "static"), 0
    return ("I" if comp == "inner" else "O"), (order + m) // z
