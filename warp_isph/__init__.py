"""warp_isph: incompressible SPH (Shao & Lo 2003 projection) sloshing on NVIDIA Warp.

Units are SI. Frame: tank frame, right-handed, z up, origin at the centre of
the tank floor (2D tanks in the x-z plane, or y-z with ``plane = "yz"``).

The names below are imported on first use, so that the numpy-only parts
(:mod:`warp_isph.rom`, :mod:`warp_isph.kinematics`, :mod:`warp_isph.motion`,
:mod:`warp_isph.analysis`) load without Warp.
"""

from importlib import import_module

from .errors import CaseError, SimulationError, WarpISPHError

__version__ = "0.1.0"

_LAZY = {"ModelBuilder": ".builder", "SolverConfig": ".config", "Control": ".model", "Model": ".model",
         "State": ".model", "Tank": ".model", "Loads": ".loads", "SolverISPH": ".solver_isph"}

__all__ = ["CaseError", "Control", "Loads", "Model", "ModelBuilder", "SimulationError", "SolverConfig",
           "SolverISPH", "State", "Tank", "WarpISPHError", "__version__"]


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'warp_isph' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
