"""Centroidal wrench cone (CWC) of a contact set (paper Sec. IV).

* ``build_quadratic_cwc``: the single quadratic cone of the paper, for the
  wrench-controlled OCP (``QuadraticCwc``, ``casadi_margin``);
* ``exact_cwc_contains`` / ``force_distribution`` / ``ExactCwc``: the exact
  cone as SOCPs (Clarabel);
* ``linear_cwc``: the linear CWC by double description (pycddlib);
* ``tune_alpha`` / ``inscribed_alpha``: choosing the inner scaling.

Wrenches are ``w = (f, tau)``, ``tau`` about a reference point, world axes
(see ``rays``).
"""

from .alpha import AlphaTuning, inscribed_alpha, sphere_directions, tune_alpha
from .casadi_form import casadi_margin
from .ellipsoid import Ellipsoid, minimum_volume_ellipsoid
from .exact import ExactCwc, ForceDistribution, exact_cwc_contains, force_distribution
from .linear import LinearCwc, linear_cwc
from .quadratic import PAPER_ALPHA, QuadraticCwc, build_quadratic_cwc, build_quadratic_cwc_from_contacts
from .rays import ContactSet, make_contact_set, wrench_map, wrench_rays

__all__ = [
    "AlphaTuning", "ContactSet", "Ellipsoid", "ExactCwc", "ForceDistribution", "LinearCwc", "PAPER_ALPHA",
    "QuadraticCwc", "build_quadratic_cwc", "build_quadratic_cwc_from_contacts", "casadi_margin",
    "exact_cwc_contains", "force_distribution", "inscribed_alpha", "linear_cwc", "make_contact_set",
    "minimum_volume_ellipsoid", "sphere_directions", "tune_alpha", "wrench_map", "wrench_rays",
]
