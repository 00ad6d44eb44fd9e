"""The cone constraint as a CasADi expression, for the wrench-controlled OCP.

With the padded form of ``QuadraticCwc.padded`` (``w = B6 z6``), the inner
cone ``alpha d . z - ||Q z|| >= 0`` is written smoothly as

    g(z6) = alpha d6 . z6 - sqrt(||Q6 z6||^2 + eps^2) >= 0.

``g`` is smooth everywhere (the norm is not at ``Q z = 0``, the axis), and
``g <= alpha d . z - ||Q z||``, so ``g >= 0`` is slightly conservative: it
excludes a band of width about ``eps / alpha`` (along d) around the apex;
the apex itself (zero wrench, free fall) is excluded since
``g(0) = -eps``. Choose eps in wrench units, e.g. 1e-3 m g.
"""

from __future__ import annotations

import casadi as ca
import numpy as np


def casadi_margin(z6, B6, d6, Q6, alpha, eps):
    """Smooth margin ``alpha d6 . z6 - sqrt(||Q6 z6||^2 + eps^2)``.

    Args:
        z6: Span coordinates, a CasADi SX/MX (6, 1) or numbers (6,).
        B6: Padded basis (6, 6) from ``padded()``; the margin depends on z6
            alone (``w = B6 z6`` is the OCP's business) but it is taken so
            that ``casadi_margin(z6, *cone.padded(), alpha, eps)`` reads as
            one call; its shape is checked.
        d6: Padded direction (6,), numbers or a CasADi parameter.
        Q6: Padded shape (6, 6), numbers or a CasADi parameter.
        alpha: Inner scaling, number or CasADi parameter.
        eps: Smoothing [wrench units], > 0 for a smooth constraint.

    Returns:
        A CasADi expression (DM for numeric inputs) of shape (1, 1).
    """
    basis_shape = tuple(B6.shape) if hasattr(B6, "shape") else np.shape(B6)
    if basis_shape != (6, 6):
        raise ValueError(f"B6 must be 6 x 6, got {basis_shape}")
    z = z6 if isinstance(z6, (ca.SX, ca.MX)) else ca.DM(np.asarray(z6, dtype=float).reshape(6, 1))
    direction = d6 if isinstance(d6, (ca.SX, ca.MX)) else ca.DM(np.asarray(d6, dtype=float).reshape(6, 1))
    shape = Q6 if isinstance(Q6, (ca.SX, ca.MX)) else ca.DM(np.asarray(Q6, dtype=float))
    return alpha * ca.dot(direction, z) - ca.sqrt(ca.sumsqr(ca.mtimes(shape, z)) + eps ** 2)
