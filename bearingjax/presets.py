"""Ready-made systems from the literature."""

import numpy as np

from ._geometry import BallBearing, Material
from ._rotor import Rotor, Spindle

# The paper's Table 6 (Hz): (prior model [3], proposed without F_c/M_G, proposed with F_c/M_G).
JANG_JEONG_2004_TABLE6 = {
    "cage f_c": (71.63, 72.06, 76.72),
    "ball spin f_b": (460.30, 461.11, 500.91),
    "outer l=15 (radial)": (1146.10, 1146.52, 1227.60),
    "outer l=16 (axial)": (1146.10, 1146.10, 1227.60),
    "outer l=17 (radial)": (1146.10, 1146.10, 1227.60),
    "inner l=15 (radial)": (1353.90, 1650.47, 1272.40),
    "inner l=16 (axial)": (1520.57, 1517.15, 1439.10),
    "inner l=17 (radial)": (1687.24, 1680.81, 1605.73),
    "ball l=2, 2f_b - f_c (radial)": (848.97, 850.07, 925.09),
    "ball l=2, 2f_b (axial)": (920.60, 922.23, 1001.82),
    "ball l=2, 2f_b + f_c (radial)": (992.23, 994.39, 1078.54),
}
# Natural frequencies quoted in Section 3.1 at 10000 rpm (Hz).
JANG_JEONG_2004_MODES = {
    "backward rocking": 657.0,
    "forward rocking": 745.0,
    "radial": 2361.0,
    "axial": 3073.0,
}


def jang_jeong_2004_bearing(
    material: Material | None = None, race_control: str = "outer"
) -> BallBearing:
    """The ball bearing of the paper's Table 2 (Z = 16, D = 22.23 mm, d_m = 125.26 mm,
    r_i = r_o = 11.63 mm, P_d = 0.43 mm); bearing steel assumed (the paper gives no material);
    outer-race control as in the paper unless `race_control="inner"`."""
    return BallBearing.from_mm(
        n_balls=16,
        ball_diameter=22.23,
        pitch_diameter=125.26,
        inner_groove_radius=11.63,
        outer_groove_radius=11.63,
        diametral_clearance=0.43,
        material=material,
        race_control=race_control,
    )


def jang_jeong_2004_rotor() -> Rotor:
    """The rotor of Table 1 with the inertia labels corrected (see `bearingjax._rotor`):
    mass 0.86 kg, transverse inertia 7.534e-3 kg m^2, polar inertia 3.985e-3 kg m^2."""
    return Rotor(mass=0.86, transverse_inertia=7.534e-3, polar_inertia=3.985e-3)


def jang_jeong_2004(
    speed_rpm: float = 10_000.0,
    arrangement: str = "face_to_face",
    centrifugal: bool = True,
    gyroscopic: bool = True,
    preload: float = 10e3,
    race_control: str = "outer",
    **kwargs,
) -> Spindle:
    """The paper's spindle (Tables 1-2): two bearings 80 mm apart about the mass centre,
    10 kN axial preload, 10000 rpm, inner rings rotating. Other keywords go to the
    [`bearingjax.Spindle`][]'s fields (e.g. `loads`, `contact_loss`).

    **Arrangement.** Not stated in the paper. With the Table 1-2 data, face-to-face gives
    rocking modes at 626/714 Hz against the paper's 657/745 Hz, back-to-back 1928/2016 Hz;
    only face-to-face is consistent with the paper, so it is the default (a parameter).
    `race_control`: the paper's `"outer"`, or `"inner"` (see [`bearingjax.BallBearing`][]).
    """
    return Spindle.two_bearing(
        jang_jeong_2004_rotor(),
        jang_jeong_2004_bearing(race_control=race_control),
        span=0.08,
        preload=preload,
        speed_rpm=speed_rpm,
        arrangement=arrangement,
        centrifugal=centrifugal,
        gyroscopic=gyroscopic,
        **kwargs,
    )


def jang_jeong_2004_case(case: int, amplitude: float = 1e-6, ball_phases="random", seed: int = 0):
    """Waviness of the paper's two-bearing cases (Section 3.3), one [`bearingjax.Waviness`][] per
    bearing (left = bearing 0 at z = -40 mm, right = bearing 1).

    - case 1: left bearing ball waviness of order 2, right bearing inner race order 16;
    - case 2: left bearing inner race order 15, right bearing outer race order 16.

    Amplitude 1 um (Table 2), radial waviness (`p` of Eqs 1-2; the paper does not give axial
    amplitudes for these cases, so `q = 0`), race phases 0.

    **Ball phases.** The paper does not say how the 16 balls' waviness phases relate. With
    identical phases the radial forces of the balls cancel around the pitch circle and ball
    waviness gives only the axial line `2 f_b`; the paper's Fig 5 shows the radial lines
    `2 f_b +- f_c`, so the balls cannot all be alike. We default to independent uniformly
    random phases (`seed`), which is also what a real set of balls looks like; `"identical"`
    is available to show the difference (`experiments/paper_cases.py --ball-phases`).
    """
    from ._waviness import BallWaviness, RaceWaviness, Waviness

    z = 16
    if case == 1:
        return (
            Waviness(z, balls=BallWaviness.uniform(z, 2, amplitude, ball_phases, seed)),
            Waviness(z, inner_radial=RaceWaviness.single(16, amplitude)),
        )
    if case == 2:
        return (
            Waviness(z, inner_radial=RaceWaviness.single(15, amplitude)),
            Waviness(z, outer_radial=RaceWaviness.single(16, amplitude)),
        )
    raise ValueError(f"case must be 1 or 2, got {case!r}")


# ISO 15242 rig (see `iso15242_rig`): the axial test loads we use (N), by bearing size. Our
# choice for these sizes, light enough to leave the contact stress far below service; ISO
# 15242-2 tabulates its loads by the bearing's outside diameter (its table was not available
# to us): set `axial_load` from the edition your test follows.
ISO15242_AXIAL_LOADS = {"6304": 100.0, "7008": 150.0}


def bearing_6304(material: Material | None = None) -> BallBearing:
    """A 6304-size deep-groove ball bearing (bore 20 mm, outside 52 mm): 7 balls of 9.525 mm
    (3/8 in) on a 36 mm pitch circle, groove radii 52 % (inner) and 53 % (outer) of the
    ball's diameter, 12 um diametral clearance (the normal group's middle). Representative
    values, not a maker's data; the free contact angle is 9.1 deg."""
    return BallBearing.from_mm(
        n_balls=7,
        ball_diameter=9.525,
        pitch_diameter=36.0,
        inner_groove_radius=0.52 * 9.525,
        outer_groove_radius=0.53 * 9.525,
        diametral_clearance=0.012,
        material=material,
    )


def iso15242_rig(
    bearing: BallBearing | None = None,
    axial_load: float = ISO15242_AXIAL_LOADS["6304"],
    speed_rpm: float = 1800.0,
    outer_ring_mass: float = 0.063,
    outer_ring_inertia: float = 2.0e-5,
    **kwargs,
) -> Spindle:
    """A bearing on an ISO 15242 vibration rig: the inner ring driven at `speed_rpm` (1800
    rpm, the standard's) by a spindle stiff enough to count as rigid, an axial load (N) on
    the outer ring, which is otherwise free; the pickup reads the outer ring's radial
    velocity, judged in [`bearingjax.iso15242_bands`][].

    **Model.** The moving body is the outer ring (`outer_ring_mass` kg, transverse inertia
    `outer_ring_inertia` kg m^2 about its centre; defaults: a 6304's ring, 63 g), on one
    bearing at its centre; it does not spin (polar inertia 0: no gyroscopic coupling). The
    ball forces depend on the inner ring's displacement relative to the outer ring, so the
    generalised coordinate `q` of every result is that relative displacement: the outer ring
    moves by `-q` (the pickup's velocity is `-v_x`, the same band levels), and the bearing
    loads are those on the inner ring. The axial load is a constant thrust
    ([`bearingjax.Spindle.thrust`][]) that holds the bearing at `axial_load` (the
    spindle's `preload`), as the rig's load (spring or pneumatic) does: `preload_mode`
    `"force"`.

    **Arguments:** `bearing` (default [`bearingjax.presets.bearing_6304`][]); `axial_load`
    (N; see `ISO15242_AXIAL_LOADS`: 100 N for a 6304 size, 150 N for a 7008 size, our
    choice); other keywords go to the [`bearingjax.Spindle`][]'s fields.
    """
    if bearing is None:
        bearing = bearing_6304()
    return Spindle(
        rotor=Rotor(mass=outer_ring_mass, transverse_inertia=outer_ring_inertia, polar_inertia=0.0),
        bearings=(bearing,),
        positions=(0.0,),
        contact_signs=(1.0,),
        speed=speed_rpm * 2.0 * np.pi / 60.0,
        preload=axial_load,
        **kwargs,
    )
