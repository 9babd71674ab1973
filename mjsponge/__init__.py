"""mjsponge: porous sponges and SPH water in MuJoCo Warp scenes."""

from .config import ConfigError
from .simulation import Simulation, SimulationDiverged, load

__all__ = ["ConfigError", "Simulation", "SimulationDiverged", "load"]
__version__ = "0.1.0"
