"""Rotor channels at an axial station: where a sensor on the rotor sits.

The model's rotor channels are the mass centre's `x, y, z` (m) and the tilts `theta_x, theta_y`
(rad). A sensor at axial position `a` (m from the mass centre, along the rotor axis, the sign
of [`bearingjax.Spindle`][]'s `positions`) sees the rigid rotor's axis there:

    x@a = x + a theta_y,    y@a = y - a theta_x,    z@a = z,

the same rigid-body motion the bearings see at their own stations (Eq 10,
`bearingjax._bearing._rigid_motion` at azimuth 0 and 90 degrees; tested against it). Channel
names: `"x@0.05"`, `"y@-0.06"`, `"z@0"` (a number in metres). They are accepted wherever a
rotor channel is: measured spectra and identification, [`bearingjax.rotor_signal`][], the
readers' channel maps.
"""

import re

STATION = re.compile(r"^([xyz])@([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)$")


def parse_station(name: str):
    """`(axis, position in m)` of a station channel name (`"x@0.05"`), or None."""
    m = STATION.match(name) if isinstance(name, str) else None
    return None if m is None else (m.group(1), float(m.group(2)))


def station_signal(channels: dict, name: str):
    """The station channel `name` from a dict of rotor channels (`x, y, z, theta_x, theta_y`:
    time signals, spectra or line amplitudes: the combination is linear)."""
    axis, a = parse_station(name)
    if axis == "x":
        return channels["x"] + a * channels["theta_y"]
    if axis == "y":
        return channels["y"] - a * channels["theta_x"]
    return channels["z"]


def with_stations(channels: dict, names) -> dict:
    """`channels` with the station channels among `names` added."""
    extra = {k: station_signal(channels, k) for k in names if parse_station(k) is not None}
    return {**channels, **extra} if extra else channels
