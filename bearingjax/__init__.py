"""bearingjax: differentiable vibration of rotors on wavy ball bearings (Jang & Jeong 2004)."""

import importlib.metadata

from . import _config as _config  # enables float64 before anything computes
from . import presets as presets
from ._ball import (
    BallContext as BallContext,
    BallInputs as BallInputs,
    BallState as BallState,
    context_from_bearing as context_from_bearing,
    solve_balls as solve_balls,
    solve_balls_optimistix as solve_balls_optimistix,
)
from ._bearing import (
    ContactPerturbation as ContactPerturbation,
    ball_inputs as ball_inputs,
    preload_offset as preload_offset,
    rotor_load as rotor_load,
)
from ._config import PrecisionError as PrecisionError
from ._frequencies import (
    SpectralLine as SpectralLine,
    classic_frequencies as classic_frequencies,
    principal_lines as principal_lines,
    sideband_lines as sideband_lines,
    table6_lines as table6_lines,
)
from ._geometry import BallBearing as BallBearing, Material as Material
from ._hertz import (
    ellipk_ellipe as ellipk_ellipe,
    ellipticity as ellipticity,
    hertz_constant as hertz_constant,
)
from ._operating_point import (
    OperatingPoint as OperatingPoint,
    SolverError as SolverError,
    operating_point as operating_point,
    operating_point_traced as operating_point_traced,
    spindle_operating_point as spindle_operating_point,
)
from ._rotor import (
    ARRANGEMENTS as ARRANGEMENTS,
    NaturalMode as NaturalMode,
    Rotor as Rotor,
    Spindle as Spindle,
    bearing_loads as bearing_loads,
    bearing_stiffness as bearing_stiffness,
    campbell as campbell,
    natural_frequencies as natural_frequencies,
    rotor_stiffness as rotor_stiffness,
)

try:
    __version__ = importlib.metadata.version("bearingjax")
except importlib.metadata.PackageNotFoundError:  # pragma: no cover
    __version__ = "0.0.0"
from ._io import save_figure as save_figure, write_json as write_json  # noqa: E402
from ._dynamics import (  # noqa: E402
    RotorModel as RotorModel,
    SimulationResult as SimulationResult,
    bearing_loads_at as bearing_loads_at,
    prepare as prepare,
    simulate as simulate,
    vector_field as vector_field,
)
from ._solvers import RKF45 as RKF45, get_solver as get_solver  # noqa: E402
from ._waviness import (  # noqa: E402
    BallWaviness as BallWaviness,
    RaceWaviness as RaceWaviness,
    Waviness as Waviness,
    paper_phase_convention as paper_phase_convention,
)
from ._spectrum import (  # noqa: E402
    Peak as Peak,
    Spectrum as Spectrum,
    amplitude_spectrum as amplitude_spectrum,
    candidate_lines as candidate_lines,
    find_peaks as find_peaks,
    label_peaks as label_peaks,
    labelled_peaks as labelled_peaks,
    line_contexts as line_contexts,
    peak_table as peak_table,
    plot_spectrum as plot_spectrum,
)
from ._identify import (  # noqa: E402
    IdentificationResult as IdentificationResult,
    MeasuredSpectrum as MeasuredSpectrum,
    Unknown as Unknown,
    identify as identify,
)
