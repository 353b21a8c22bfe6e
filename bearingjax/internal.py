# ruff: noqa: I001  (grouped in the order the physics flows, as in bearingjax/__init__.py)
"""Pieces for advanced users and for bearingjax's own notebooks, experiments and tests.

The top level, `bearingjax`, is the user's API: build a bearing and a spindle, find their
operating point, simulate, take spectra, identify, run a Monte Carlo. This module holds what lies
under it (as `equinox.internal` does for equinox): the ball-level equilibrium and its inputs, the
Hertz constants, the load function and vector field of the time solve, spectrum cores, solver
pieces, the identification misfit and the independent numpy reference model. These names are
documented and tested, but they may change between releases without notice; the top level will
not.

Use them as `from bearingjax.internal import solve_balls` or
`import bearingjax.internal as bji`.
"""

# Hertz contact (Eq 13) and one ball's equilibrium (Eqs 9-20).
from ._hertz import ellipk_ellipe as ellipk_ellipe
from ._hertz import ellipticity as ellipticity
from ._hertz import hertz_constant as hertz_constant
from ._ball import BallContext as BallContext
from ._ball import BallInputs as BallInputs
from ._ball import BallState as BallState
from ._ball import context_from_bearing as context_from_bearing
from ._ball import solve_balls as solve_balls
from ._ball import solve_balls_optimistix as solve_balls_optimistix

# One bearing on the rotor (Eq 10, Eqs 21-22) and the preload.
from ._bearing import ContactPerturbation as ContactPerturbation
from ._bearing import ball_inputs as ball_inputs
from ._bearing import preload_offset as preload_offset
from ._bearing import rotor_load as rotor_load
from ._rotor import ball_azimuths as ball_azimuths
from ._housing import housed_matrices as housed_matrices
from ._operating_point import convergence_map as convergence_map

# The time solve's pieces: load function, vector field, solver tableaux, state scaling.
from ._solvers import get_solver as get_solver
from ._model import NEWTON_STEPS_DYNAMIC as NEWTON_STEPS_DYNAMIC
from ._dynamics import bearing_loads_at as bearing_loads_at
from ._dynamics import default_max_steps as default_max_steps
from ._dynamics import vector_field as vector_field

# The spectral engine's second derivatives.
from ._spectral import SecondOrderTerms as SecondOrderTerms
from ._spectral import second_order_terms as second_order_terms

# Spectrum cores (jnp, differentiable) and windows.
from ._spectrum import amplitude_core as amplitude_core
from ._spectrum import spectrum_core as spectrum_core
from ._spectrum import window_function as window_function

# Monte Carlo and identification internals.
from ._montecarlo.distributions import flat_parameters as flat_parameters
from ._montecarlo.distributions import parameter_names as parameter_names
from ._montecarlo.statistics import convergence as convergence
from ._montecarlo.linear import linear_model_for as linear_model_for

# Process-wide configuration (precision, the XLA:CPU scheduler setting) and the numpy reference.
from ._reference import ReferenceRotor as ReferenceRotor
