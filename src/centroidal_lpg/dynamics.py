"""Exact Newton-Euler centroidal dynamics (paper eq. 4 and 5), scaled.

Scaling (what the OCP works with):
    * positions in [m], time in [s];
    * forces in units of the robot's weight m*g0 (``f_hat = f / (m g0)``);
    * torques in [m] (``tau_hat = tau / (m g0)``);
    * angular momentum per unit mass ``l = L_c / m`` [m^2/s].

With these units the dynamics of the state ``x = (c, dc, l)`` read

    ddc = g0 * sum_j f_hat_j + g                                  (4a)
    dl  = g0 * sum_j (p_j - c) x f_hat_j                          (4b)

for point forces, and for the 6D wrench ``(f_hat, tau_hat_r)`` taken about a
reference point r (the CWC is built about it, see :mod:`centroidal_lpg.cwc`)

    ddc = g0 * f_hat + g                                          (5a)
    dl  = g0 * (tau_hat_r + (r - c) x f_hat)                      (5b)

which are eq. (5) with the torque moved from the world origin to r. The
OCP (:mod:`centroidal_lpg.ocp.problem`) integrates them in closed form.
"""

from __future__ import annotations

import numpy as np

G0 = 9.81
"""Gravity magnitude [m/s^2]."""
GRAVITY = np.array([0.0, 0.0, -G0])
"""Gravity vector in the world frame [m/s^2]."""
STATE_SIZE = 9
"""Size of the centroidal state (c, dc, l)."""
