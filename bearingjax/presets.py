"""Ready-made systems from the literature."""

from ._geometry import BallBearing, Material
from ._rotor import Rotor, Spindle


def jang_jeong_2004_bearing(material: Material | None = None) -> BallBearing:
    """The ball bearing of the paper's Table 2 (Z = 16, D = 22.23 mm, d_m = 125.26 mm,
    r_i = r_o = 11.63 mm, P_d = 0.43 mm); bearing steel assumed (the paper gives no material)."""
    return BallBearing.from_mm(
        n_balls=16,
        ball_diameter=22.23,
        pitch_diameter=125.26,
        inner_groove_radius=11.63,
        outer_groove_radius=11.63,
        diametral_clearance=0.43,
        material=material,
    )


def jang_jeong_2004_rotor() -> Rotor:
    """The rotor of Table 1 with the inertia labels corrected (see ``bearingjax._rotor``):
    mass 0.86 kg, transverse inertia 7.534e-3 kg m^2, polar inertia 3.985e-3 kg m^2."""
    return Rotor(mass=0.86, transverse_inertia=7.534e-3, polar_inertia=3.985e-3)


def jang_jeong_2004(
    speed_rpm: float = 10_000.0,
    arrangement: str = "face_to_face",
    centrifugal: bool = True,
    gyroscopic: bool = True,
    preload: float = 10e3,
) -> Spindle:
    """The paper's spindle (Tables 1-2): two bearings 80 mm apart about the mass centre,
    10 kN axial preload, 10000 rpm, inner rings rotating.

    **Arrangement.** Not stated in the paper. With the Table 1-2 data, face-to-face gives
    rocking modes at 626/714 Hz against the paper's 657/745 Hz, back-to-back 1928/2016 Hz;
    only face-to-face is consistent with the paper, so it is the default (a parameter).
    """
    return Spindle.two_bearing(
        jang_jeong_2004_rotor(),
        jang_jeong_2004_bearing(),
        span=0.08,
        preload=preload,
        speed_rpm=speed_rpm,
        arrangement=arrangement,
        centrifugal=centrifugal,
        gyroscopic=gyroscopic,
    )
