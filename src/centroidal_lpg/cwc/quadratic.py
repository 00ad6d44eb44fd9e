"""The quadratic approximation of the centroidal wrench cone (paper Sec. IV-B, C).

The cone lives in the linear span of the contact wrenches, with coordinates
``z = basis^T w`` (r = 6, or fewer for one or two point contacts). It reads

    K(alpha) = { w = basis z :  ||Q z|| <= alpha d . z }

with a unit direction ``d`` and a symmetric PSD shape ``Q`` (``Q d = 0``).
``alpha = 1`` is the outer cone: it contains every ray of the linearised
cones (hence their hull, the linear CWC). Its section by the plane
``d . z = 1`` is the centred Löwner-John ellipsoid of the rays' section,
built as in the paper:

    (i)   d0 from QP (18),
    (ii)  the Löwner-John ellipsoid (19) of the rays cut by the plane of d,
    (iii) the direction from its antipodal points; (ii)-(iii) are repeated,
          with over-relaxation, until the ellipsoid's centre is on the axis
          (the paper does one pass; repeating makes the guarantee below hold),
    (iv)  the Löwner-John ellipsoid centred on the axis gives Q (when the
          free one is already centred to 1e-6, it is reused).

Because the ellipsoid of (ii) is then centred on the axis, the cone shrunk
by ``alpha = 1 / (r - 1)`` (1/5 in 6D) lies inside the hull of the rays
(John's theorem), which lies inside the exact CWC since the rays lie on the
friction cones; ``1 / sqrt(r - 1)`` holds for centrally symmetric sections.

The rays lie on the friction cones, so the ellipsoid of (iv) may miss thin
slivers of the exact cone between two rays (it happens with two point
contacts). We certify the outer cone: every friction cone lies inside the
pyramid circumscribed to it with 64 sides, and if a ray of those pyramids
falls outside the cone, Q is divided by the largest ratio
``||Q z|| / d . z`` found (``outer_inflation`` >= 1), so ``alpha = 1``
contains the exact CWC. ``QuadraticCwc.guaranteed_alpha`` is the inner
scaling certified for the cone actually built: 1 / (r - 1), reduced by the
inflation and by the distance of the Löwner-John centre to the axis.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..exceptions import SolverError
from .casadi_form import casadi_margin
from .direction import antipodal_direction, initial_direction, plane_basis
from .ellipsoid import DEFAULT_TOLERANCE, Ellipsoid, minimum_volume_ellipsoid
from .rays import ContactSet, make_contact_set, wrench_rays, wrench_span

CHECK_RAYS_PER_CONE = 64
"""Sides of the circumscribed pyramids used to certify the outer cone."""

PAPER_ALPHA = 0.3
"""Inner scaling used in the paper's experiments."""

CENTRE_TOLERANCE = 1e-3
"""Largest accepted distance of the Löwner-John centre to the axis, in units
of the ellipsoid's own radius (each 1e-3 costs about 0.5 % of the
guaranteed alpha)."""

CENTRED_OFFSET = 1e-6
"""Below this centre offset the free Löwner-John ellipsoid, recentred and
grown to contain the points, is taken as the centred one (step iv) instead
of solving again: it is then feasible for that problem and optimal up to the
offset, and it saves a third of the build on symmetric sets."""

MAX_DIRECTION_UPDATES = 50
"""Cap on the (ii)-(iii) passes (TALOS needs 1 to 4, seeded random sets with wide
cones up to 23)."""

MAX_CONTRACTION = 0.7
"""Largest contraction rate used for over-relaxation (factor 1 / (1 - rate)
<= 3.3); larger factors overshoot on wide cones (seeded random sets)."""


@dataclass(frozen=True)
class QuadraticCwc:
    """A quadratic (Lorentz-type) cone approximating a centroidal wrench cone.

    Attributes:
        basis: Orthonormal basis of the cone's linear span, shape (6, r).
        direction: Unit axis d in span coordinates, shape (r,).
        shape: Symmetric PSD Q, shape (r, r), with ``Q d = 0``.
        alpha: Inner scaling used by ``contains``/``margin`` by default.
        reference_point: Torque reference point [m], shape (3,), world frame.
        guaranteed_alpha: Largest alpha certified inside the rays' hull (and
            so inside the exact CWC), up to the ellipsoid tolerance.
        centre_offset: Distance of the free Löwner-John centre to the axis in
            the final plane, in units of its radius.
        outer_inflation: Factor (>= 1) the rays' ellipsoid was grown by so
            that the outer cone contains every friction cone.
        direction_updates: Passes of steps (ii)-(iii) done.
        ellipsoid_iterations: Interior-point iterations over every ellipsoid.
    """

    basis: np.ndarray
    direction: np.ndarray
    shape: np.ndarray
    alpha: float
    reference_point: np.ndarray
    guaranteed_alpha: float
    centre_offset: float
    outer_inflation: float
    direction_updates: int
    ellipsoid_iterations: int

    casadi_margin = staticmethod(casadi_margin)
    """``casadi_form.casadi_margin``, reachable from the class too."""

    @property
    def rank(self) -> int:
        """Dimension r of the cone's span (6, or 5 / 3 for degenerate sets)."""
        return self.basis.shape[1]

    @property
    def john_alpha(self) -> float:
        """``1 / (r - 1)``: the inner scaling John's theorem guarantees (1/5 in 6D)."""
        return 1.0 / (self.rank - 1)

    @property
    def symmetric_alpha(self) -> float:
        """``1 / sqrt(r - 1)``: the guarantee for centrally symmetric sections."""
        return 1.0 / np.sqrt(self.rank - 1)

    @property
    def direction_wrench(self) -> np.ndarray:
        """The axis in wrench space, ``basis d``, shape (6,)."""
        return self.basis @ self.direction

    @property
    def shape_wrench(self) -> np.ndarray:
        """``basis Q basis^T``, shape (6, 6): the shape in wrench space."""
        return self.basis @ self.shape @ self.basis.T

    def with_alpha(self, alpha: float) -> "QuadraticCwc":
        """The same cone with another default inner scaling."""
        if alpha <= 0:
            raise ValueError(f"alpha must be > 0, got {alpha}")
        return replace(self, alpha=float(alpha))

    def coordinates(self, wrench: np.ndarray) -> np.ndarray:
        """Span coordinates ``z = basis^T w``, shape (r,) (or (M, r) for (M, 6))."""
        return np.asarray(wrench, dtype=float) @ self.basis

    def margin(self, wrench: np.ndarray, alpha: float | None = None) -> np.ndarray | float:
        """``alpha d . z - ||Q z||`` with ``z = basis^T w`` (>= 0 inside) [wrench units].

        Accepts one wrench (6,) or a batch (M, 6). Components of ``w`` out of
        the span are ignored; ``contains`` checks them.
        """
        a = self.alpha if alpha is None else alpha
        z = self.coordinates(wrench)
        value = a * (z @ self.direction) - np.linalg.norm(z @ self.shape, axis=-1)
        return float(value) if np.ndim(value) == 0 else value

    def contains(self, wrench: np.ndarray, alpha: float | None = None, tol: float = 1e-9) -> bool | np.ndarray:
        """Whether ``w`` is in the span and in ``K(alpha)``.

        Args:
            wrench: One wrench (6,) or a batch (M, 6), about ``reference_point``.
            alpha: Scaling (default ``self.alpha``; 1 = outer cone).
            tol: Tolerance relative to ``||w||`` (the cone is scale invariant).
        """
        wrench = np.asarray(wrench, dtype=float)
        scale = np.linalg.norm(wrench, axis=-1)
        off_span = np.linalg.norm(wrench - self.coordinates(wrench) @ self.basis.T, axis=-1)
        inside = (off_span <= tol * scale) & (self.margin(wrench, alpha) >= -tol * scale)
        return bool(inside) if inside.ndim == 0 else inside

    def boundary(self, unit_directions: np.ndarray, alpha: float | None = None) -> np.ndarray:
        """Wrenches on the boundary of ``K(alpha)`` on the plane ``d . z = 1``.

        Args:
            unit_directions: Unit vectors of the plane's coordinates, shape
                (M, r - 1) (the plane basis is ``plane_basis(direction)``).
            alpha: Scaling (default ``self.alpha``).

        Returns:
            Wrenches (M, 6) with ``margin(w, alpha) = 0``.
        """
        a = self.alpha if alpha is None else alpha
        plane = plane_basis(self.direction)
        shape_in_plane = plane.T @ self.shape @ plane
        offsets = a * np.linalg.solve(shape_in_plane, np.asarray(unit_directions, dtype=float).T).T
        return (self.direction + offsets @ plane.T) @ self.basis.T

    def ray_extent(self, origin_wrench: np.ndarray, direction_wrench: np.ndarray,
                   alpha: float | None = None) -> float:
        """Largest s with ``w0 + s v`` in ``K(alpha)`` (closed form; ``inf`` if
        the ray stays inside). w0 must be inside, v in the span."""
        a = self.alpha if alpha is None else alpha
        z0, v = self.coordinates(origin_wrench), self.coordinates(direction_wrench)
        # (a d.z)^2 - |Q z|^2 along z0 + s v is the quadratic c2 s^2 + 2 c1 s + c0 >= 0.
        d0, dv = a * (self.direction @ z0), a * (self.direction @ v)
        q0, qv = self.shape @ z0, self.shape @ v
        c2, c1, c0 = dv * dv - qv @ qv, d0 * dv - q0 @ qv, d0 * d0 - q0 @ q0
        if dv >= 0.0 and (c2 > 0.0 or (c2 == 0.0 and c1 >= 0.0)):
            return float("inf")  # v points into the cone: the ray never leaves
        if c2 == 0.0:
            return float(-c0 / (2.0 * c1))
        # c2 < 0: larger root; c2 > 0 (v in the opposite nappe): smaller root.
        return float((-c1 - np.sqrt(max(c1 * c1 - c0 * c2, 0.0))) / c2)

    def padded(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Fixed-size (6D) form for an OCP with one layout whatever the contacts.

        Returns:
            ``(B6, d6, Q6)``: ``B6`` (6, 6) is ``basis`` padded with zero
            columns, ``d6`` (6,) and ``Q6`` (6, 6) are ``direction`` and
            ``shape`` padded with zeros, so that ``w = B6 z6`` and
            ``alpha d6 . z6 - ||Q6 z6|| >= 0`` is the cone for any z6; the
            padded components of z6 are free (regularise them in the OCP).
        """
        r = self.rank
        basis6 = np.zeros((6, 6))
        basis6[:, :r] = self.basis
        direction6 = np.zeros(6)
        direction6[:r] = self.direction
        shape6 = np.zeros((6, 6))
        shape6[:r, :r] = self.shape
        return basis6, direction6, shape6


def _rays_in_plane(rays: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plane basis V (r, r - 1) and the rays cut by ``{d . z = 1}`` in its coordinates (M, r - 1)."""
    plane = plane_basis(direction)
    return plane, (rays / (direction @ rays)).T @ plane


def build_quadratic_cwc_from_contacts(contacts: ContactSet, alpha: float = PAPER_ALPHA, rays_per_cone: int = 4,
                                      eps: float = DEFAULT_TOLERANCE) -> QuadraticCwc:
    """``build_quadratic_cwc`` for a validated ``ContactSet``."""
    if alpha <= 0:
        raise ValueError(f"alpha must be > 0, got {alpha}")
    rays_wrench = wrench_rays(contacts, rays_per_cone)
    basis = wrench_span(rays_wrench)
    rays = basis.T @ rays_wrench
    rays /= np.linalg.norm(rays, axis=0)
    direction = initial_direction(rays)
    iterations = 0
    relaxation, previous_offset, weights = 1.0, None, None
    for update in range(MAX_DIRECTION_UPDATES + 1):
        plane, points = _rays_in_plane(rays, direction)
        free = minimum_volume_ellipsoid(points, eps=eps, weights=weights)
        weights = free.weights  # the same rays on a nearby plane: warm start
        iterations += free.iterations
        offset = float(np.sqrt(free.centre @ free.shape @ free.centre))
        if offset <= CENTRE_TOLERANCE or update == MAX_DIRECTION_UPDATES:
            break
        # The pass contracts the offset linearly; extrapolate with the observed rate.
        if previous_offset is not None:
            rate = offset / previous_offset
            relaxation = 1.0 / (1.0 - min(rate, MAX_CONTRACTION)) if rate < 1.0 else 1.0
        previous_offset = offset
        target = antipodal_direction(direction, plane, free)
        candidate = direction + relaxation * (target - direction)
        candidate /= np.linalg.norm(candidate)
        if (candidate @ rays).min() <= 0.0:
            candidate = target
        if (candidate @ rays).min() <= 0.0:
            break  # the plane would not cut every ray: keep the last valid one
        direction = candidate
    if offset <= CENTRED_OFFSET:
        reach = np.einsum("mi,ij,mj->m", points, free.shape, points).max()
        centred = Ellipsoid(free.shape / reach, np.zeros_like(free.centre), free.weights, 0, free.converged)
    else:
        centred = minimum_volume_ellipsoid(points, centred=True, eps=eps, weights=weights)
    iterations += centred.iterations
    eigenvalues, axes = np.linalg.eigh(centred.shape)
    shape = plane @ (axes * np.sqrt(eigenvalues)) @ axes.T @ plane.T
    check_rays = basis.T @ wrench_rays(contacts, CHECK_RAYS_PER_CONE, circumscribed=True)
    heights = direction @ check_rays
    if heights.min() <= 0.0:
        raise SolverError("not_bounded", update, "a friction cone reaches the plane orthogonal to the axis: no "
                          "quadratic cone around it contains the exact CWC (try more rays_per_cone)")
    inflation = max(1.0, float((np.linalg.norm(shape @ check_rays, axis=0) / heights).max()))
    shape = shape / inflation
    return QuadraticCwc(basis=basis, direction=direction, shape=0.5 * (shape + shape.T), alpha=float(alpha),
                        reference_point=contacts.reference_point.copy(),
                        guaranteed_alpha=_certified_alpha(free, centred, offset) / inflation,
                        centre_offset=offset, outer_inflation=inflation, direction_updates=update,
                        ellipsoid_iterations=iterations)


def _certified_alpha(free: Ellipsoid, centred: Ellipsoid, offset: float) -> float:
    """Largest rho with ``{||x||_A0 <= rho}`` inside ``{||x - c||_A <= 1/n}``.

    John: the free ellipsoid (A, c) shrunk by 1/n about its centre lies in
    the hull; ``||x - c||_A <= sqrt(lambda_max(A0^-1 A)) ||x||_A0 + ||c||_A``.
    """
    dim = len(free.centre)
    cholesky = np.linalg.cholesky(centred.shape)
    inverse = np.linalg.inv(cholesky)
    stretch = np.linalg.eigvalsh(inverse @ free.shape @ inverse.T).max()
    return max(0.0, (1.0 / dim - offset) / float(np.sqrt(stretch)))


def build_quadratic_cwc(points_world, normals_world, mu, alpha: float = PAPER_ALPHA, reference_point=None,
                        rays_per_cone: int = 4, eps: float = DEFAULT_TOLERANCE) -> QuadraticCwc:
    """Quadratic approximation of the CWC of point contacts (paper Sec. IV).

    Args:
        points_world: Contact points [m], shape (N, 3) (4 corners per sole).
        normals_world: Contact normals (into the robot), shape (N, 3).
        mu: Friction coefficient(s) [-], scalar or (N,).
        alpha: Default inner scaling (0.3 in the paper; ``guaranteed_alpha``
            is the certified one, about 1/5).
        reference_point: Torque reference point [m], shape (3,); world
            origin if None. Use the CoM to read ``w = (m (c_ddot - g), L_dot)``.
        rays_per_cone: Rays of each linearised friction cone (paper: 4).
        eps: Löwner-John tolerance (see ``ellipsoid``).

    Returns:
        The cone.

    Raises:
        ValueError: Invalid contact data.
        SolverError: The contact cones do not form a pointed cone (QP (18)
            infeasible), or a friction cone is not inside the half-space
            ``d . z > 0`` of the axis found (status ``not_bounded``).
    """
    contacts = make_contact_set(points_world, normals_world, mu, reference_point)
    return build_quadratic_cwc_from_contacts(contacts, alpha, rays_per_cone, eps)
