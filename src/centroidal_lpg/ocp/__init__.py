"""The centroidal optimal control problem (paper Sec. II-E and V)."""

from .grid import ShootingGrid, build_grid
from .problem import CentroidalOcp, OcpSolution, initial_state, nominal_com_height
from .settings import OcpSettings

__all__ = ["CentroidalOcp", "OcpSettings", "OcpSolution", "ShootingGrid", "build_grid",
           "initial_state", "nominal_com_height"]
