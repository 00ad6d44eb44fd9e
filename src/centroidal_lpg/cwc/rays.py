"""Contact sets, rays of the linearised friction cones and the wrench map
(paper Sec. II-A and IV-B).

Wrench convention of the whole subpackage: ``w = (f, tau)`` in R^6 with
``f = sum_k f_k`` and ``tau = sum_k (p_k - r) x f_k`` about a reference point
``r``, every vector in world axes. Contact point ``k`` has a Coulomb cone
``||f_k - (n_k . f_k) n_k|| <= mu_k (n_k . f_k)`` around its unit normal
``n_k`` (pointing out of the environment, into the robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SPAN_TOLERANCE = 1e-9
"""Singular values of the (normalised) ray matrix below this fraction of the
largest one are treated as zero: those directions are trivial (no wrench)."""


@dataclass(frozen=True)
class ContactSet:
    """Point contacts with Coulomb friction, the data every cone is built from.

    Attributes:
        points_world: Contact points [m], shape (N, 3).
        normals_world: Unit contact normals, shape (N, 3).
        mu: Friction coefficients [-], shape (N,).
        reference_point: Point about which torques are taken [m], shape (3,).
    """

    points_world: np.ndarray
    normals_world: np.ndarray
    mu: np.ndarray
    reference_point: np.ndarray

    @property
    def size(self) -> int:
        """Number of contact points N."""
        return len(self.points_world)


def make_contact_set(points_world, normals_world, mu, reference_point=None) -> ContactSet:
    """Validate and normalise contact data.

    Args:
        points_world: Contact points [m], shape (N, 3) (or (3,) for one point).
        normals_world: Contact normals, shape (N, 3); normalised here.
        mu: Friction coefficient(s) [-], scalar or shape (N,).
        reference_point: Torque reference point [m], shape (3,); the world
            origin if None.

    Raises:
        ValueError: Shapes disagree, a value is not finite, a normal is zero
            or a friction coefficient is not positive.
    """
    points = np.atleast_2d(np.asarray(points_world, dtype=float))
    normals = np.atleast_2d(np.asarray(normals_world, dtype=float))
    if points.ndim != 2 or points.shape[1] != 3 or points.shape != normals.shape or len(points) == 0:
        raise ValueError(f"points {points.shape} and normals {normals.shape} must both be (N, 3), N >= 1")
    mu_array = np.broadcast_to(np.asarray(mu, dtype=float), (len(points),)).copy()
    reference = np.zeros(3) if reference_point is None else np.asarray(reference_point, dtype=float).reshape(3)
    if not (np.isfinite(points).all() and np.isfinite(normals).all() and np.isfinite(mu_array).all()
            and np.isfinite(reference).all()):
        raise ValueError("contact data must be finite")
    lengths = np.linalg.norm(normals, axis=1)
    if (lengths < 1e-12).any():
        raise ValueError("contact normals must be non-zero")
    if (mu_array <= 0).any():
        raise ValueError(f"friction coefficients must be > 0, got {mu_array}")
    return ContactSet(points, normals / lengths[:, None], mu_array, reference)


def tangent_bases(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit vectors (t1, t2), each (N, 3), completing unit ``normals`` (N, 3)
    into right-handed frames (vectorised: this runs on every cone build)."""
    helpers = np.zeros_like(normals)
    use_x = np.abs(normals[:, 0]) < 0.9
    helpers[use_x, 0] = 1.0
    helpers[~use_x, 1] = 1.0
    t1 = np.cross(helpers, normals)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)


def rotation_contact_to_world(normal: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) whose columns are (t1, t2, n): contact frame -> world."""
    t1, t2 = tangent_bases(np.asarray(normal, dtype=float).reshape(1, 3))
    return np.column_stack([t1[0], t2[0], normal])


def wrench_map(contacts: ContactSet) -> np.ndarray:
    """Matrix G (6, 3N) with ``w = G f`` for stacked point forces f (3N,) [N].

    Block k is ``[I; [p_k - r]x]``.
    """
    blocks = []
    for point in contacts.points_world:
        x, y, z = point - contacts.reference_point
        skew = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
        blocks.append(np.vstack([np.eye(3), skew]))
    return np.hstack(blocks)


def force_rays(contacts: ContactSet, rays_per_cone: int = 4, circumscribed: bool = False) -> np.ndarray:
    """Generators of the pyramids that linearise each friction cone.

    Ray j of contact k is ``n_k + s mu_k (cos a_j t1 + sin a_j t2)`` with
    ``a_j = 2 pi j / m`` (normalised to unit length). With ``s = 1`` the rays
    lie on the cone (inscribed pyramid, inside the exact cone); with
    ``s = 1 / cos(pi / m)`` the pyramid is circumscribed (contains it).

    Args:
        contacts: The contact set.
        rays_per_cone: m >= 3.
        circumscribed: Build the circumscribed pyramid instead.

    Returns:
        Unit rays, shape (N, m, 3), world axes.
    """
    if rays_per_cone < 3:
        raise ValueError(f"rays_per_cone must be >= 3, got {rays_per_cone}")
    angles = 2.0 * np.pi * np.arange(rays_per_cone) / rays_per_cone
    spread = 1.0 / np.cos(np.pi / rays_per_cone) if circumscribed else 1.0
    t1, t2 = tangent_bases(contacts.normals_world)
    radial = np.cos(angles)[None, :, None] * t1[:, None, :] + np.sin(angles)[None, :, None] * t2[:, None, :]
    rays = contacts.normals_world[:, None, :] + spread * contacts.mu[:, None, None] * radial
    return rays / np.linalg.norm(rays, axis=2, keepdims=True)


def wrench_rays(contacts: ContactSet, rays_per_cone: int = 4, circumscribed: bool = False) -> np.ndarray:
    """Rays of the linear CWC: the force rays mapped to wrench space.

    Returns:
        Rays as columns, shape (6, N m), each normalised to unit length.
    """
    rays_force = force_rays(contacts, rays_per_cone, circumscribed)
    moments = np.cross(contacts.points_world[:, None, :] - contacts.reference_point, rays_force)
    rays = np.concatenate([rays_force, moments], axis=2).reshape(-1, 6).T
    return rays / np.linalg.norm(rays, axis=0)


def wrench_span(rays: np.ndarray) -> np.ndarray:
    """Orthonormal basis (6, r) of the linear span of wrench rays.

    ``r = 6`` (identity basis) for a generic contact set; 5 for two point
    contacts or any set of points on one line (no torque about that line);
    3 for a single point contact. The complement of the span holds the
    trivial directions of paper Sec. IV-E. The basis comes from the SVD of the
    ray matrix, so it does not depend on the order of the rays up to
    rounding; columns have a deterministic sign (largest component positive).
    """
    left, singular, _ = np.linalg.svd(rays, full_matrices=False)
    rank = int(np.sum(singular > SPAN_TOLERANCE * singular[0]))
    if rank == 6:
        return np.eye(6)
    basis = left[:, :rank]
    signs = np.sign(basis[np.argmax(np.abs(basis), axis=0), np.arange(rank)])
    return basis * signs
