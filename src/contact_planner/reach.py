"""Reach of each effector from the learned kinematic proxy.

The OCP's proxy term is -log p_i(R_i^T (c - p_i)): p_i the learned density
of the CoM c in effector i's contact frame (``config/proxies/<robot>.yaml``,
the same file through :class:`proxy_learning.KinematicProxy`). The planner
needs a convex region instead, so that "the CoM can be above these
contacts" is linear: per effector, the polytope

    P_i = { x : A_i x <= b_i },   x = R_i^T (c - p_i)  [m]

bounding the highest-density region of p_i that holds ``mass`` of its
probability. It is computed from draws of the mixture (seeded):
the draws whose log p_i is above the ``1 - mass`` quantile, and the
support function of those draws, h(d) = max_j d . x_j, along a fixed set of
directions (the 26 of the cube's faces, edges and corners, plus extra
ones). So reach in the planner and the proxy in the OCP come from the
same GMM; a step is reachable when some CoM lies in the polytope of every
contact it keeps and makes.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from proxy_learning import KinematicProxy

DEFAULT_MASS = 0.9
"""Probability mass of the highest-density region the polytopes bound."""
DEFAULT_DRAWS = 20000
"""Draws per effector (the proxy was learned from 20000 samples per effector)."""


def directions(extra: int = 0, seed: int = 0) -> np.ndarray:
    """Unit directions, shape (26 + extra, 3): the 26 of {-1, 0, 1}^3 minus 0,
    plus ``extra`` seeded uniform ones."""
    cube = np.array([d for d in itertools.product((-1.0, 0.0, 1.0), repeat=3) if any(d)])
    extra_dirs = np.random.default_rng(seed).standard_normal((extra, 3))
    stacked = np.vstack([cube, extra_dirs]) if extra else cube
    return stacked / np.linalg.norm(stacked, axis=1, keepdims=True)


@dataclass(frozen=True)
class ReachPolytope:
    """Where the CoM may be in an effector's contact frame.

    Attributes:
        effector: Effector name.
        normals: Facet normals A, shape (F, 3), unit.
        offsets: Facet offsets b [m], shape (F,).
        log_density_floor: log p_i at the region's boundary (the ``1 - mass``
            quantile) [log(1/m^3)].
        mass: Probability mass of the bounded region.
        center: Mean of the region's draws [m], shape (3,).
    """

    effector: str
    normals: np.ndarray
    offsets: np.ndarray
    log_density_floor: float
    mass: float
    center: np.ndarray

    def contains(self, com_in_contact: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
        """Whether points [m], shape (..., 3), in the contact frame are inside; shape (...)."""
        return np.all(np.asarray(com_in_contact) @ self.normals.T <= self.offsets + tolerance, axis=-1)

    def vertices(self) -> np.ndarray:
        """Vertices of the polytope [m], shape (V, 3) (for display and tests)."""
        from scipy.spatial import HalfspaceIntersection

        inside = self.chebyshev_center()
        halfspaces = np.hstack([self.normals, -self.offsets[:, None]])
        return HalfspaceIntersection(halfspaces, inside).intersections

    def chebyshev_center(self) -> np.ndarray:
        """Centre of the largest ball inside [m], shape (3,)."""
        from scipy.optimize import linprog

        cost = np.array([0.0, 0.0, 0.0, -1.0])
        rows = np.hstack([self.normals, np.ones((len(self.normals), 1))])
        result = linprog(cost, A_ub=rows, b_ub=self.offsets, bounds=[(None, None)] * 3 + [(0, None)],
                         method="highs")
        return result.x[:3]


@dataclass(frozen=True)
class RobotReach:
    """The reach polytopes of a robot's effectors.

    Attributes:
        robot: Robot name.
        polytopes: Polytope per effector that the proxy has a density for.
        settings: (mass, draws, extra directions, seed) they were made with.
    """

    robot: str
    polytopes: dict[str, ReachPolytope]
    settings: tuple[float, int, int, int] = field(default=(DEFAULT_MASS, DEFAULT_DRAWS, 0, 0))

    @classmethod
    def from_proxy(cls, proxy: KinematicProxy, mass: float = DEFAULT_MASS, draws: int = DEFAULT_DRAWS,
                   extra_directions: int = 0, seed: int = 0,
                   effectors: Sequence[str] | None = None) -> "RobotReach":
        """Polytopes from the proxy's mixtures (see the module docstring).

        Args:
            proxy: The learned proxy (what the OCP loads).
            mass: Probability mass of the bounded region, in (0, 1).
            draws: Mixture draws per effector.
            extra_directions: Facets beyond the 26 fixed ones.
            seed: Seed of the draws and the extra directions.
            effectors: Effectors to bound (default: every one of the proxy).
        """
        if not 0.0 < mass < 1.0:
            raise ValueError(f"mass must be in (0, 1), got {mass}")
        normals = directions(extra_directions, seed)
        polytopes = {}
        for index, name in enumerate(effectors or sorted(proxy.effectors)):
            mixture = proxy.effectors[name]
            points = mixture.sample(draws, np.random.default_rng([seed, index]))
            log_density = mixture.logpdf(points)
            floor = float(np.quantile(log_density, 1.0 - mass))
            kept = points[log_density >= floor]
            polytopes[name] = ReachPolytope(name, normals, (kept @ normals.T).max(axis=0), floor, mass,
                                            kept.mean(axis=0))
        return cls(proxy.robot, polytopes, (mass, draws, extra_directions, seed))

    @classmethod
    def load(cls, robot: str, **options) -> "RobotReach":
        """Polytopes from ``config/proxies/<robot>.yaml``; ``options`` as :meth:`from_proxy`."""
        return cls.from_proxy(KinematicProxy.load(robot), **options)


def common_com(reach: RobotReach, contacts: Sequence[tuple[str, np.ndarray, np.ndarray]]) -> tuple[np.ndarray, float]:
    """The CoM deepest inside the polytopes of every contact, and its depth.

    Args:
        reach: The robot's polytopes.
        contacts: (effector, position_world [m] (3,), rotation_world (3, 3)) in contact.

    Returns:
        (CoM [m], shape (3,); depth [m]: the distance it keeps from every
        facet, negative when no CoM lies in all the polytopes.)
    """
    from scipy.optimize import linprog

    rows, bounds = [], []
    for name, position, rotation in contacts:
        polytope = reach.polytopes[name]
        world_normals = polytope.normals @ np.asarray(rotation).T  # A R^T, unit rows
        rows.append(np.hstack([world_normals, np.ones((len(world_normals), 1))]))
        bounds.append(polytope.offsets + world_normals @ np.asarray(position))
    result = linprog([0.0, 0.0, 0.0, -1.0], A_ub=np.vstack(rows), b_ub=np.concatenate(bounds),
                     bounds=[(None, None)] * 3 + [(None, 1.0)], method="highs")
    return result.x[:3], float(result.x[3])
