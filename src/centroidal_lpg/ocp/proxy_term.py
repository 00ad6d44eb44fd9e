"""The kinematic proxy term -sum_i log p_i(c) of the OCP cost (paper Sec. III).

p_i is the learned density of the CoM in the frame of effector i
(``config/proxies/<robot>.yaml``, written by :mod:`proxy_learning`). The OCP
passes each effector's placement and activity as parameters, so the term is
``sum_i a_i log p_i(R_i^T (c - p_i))`` with a_i in {0, 1}.
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca

from ..robot import CONFIG_DIR, RobotModel


def proxy_path(robot_name: str) -> Path:
    """File of the learned proxy of a robot."""
    return CONFIG_DIR / "proxies" / f"{robot_name}.yaml"


def load_proxy(robot: RobotModel):
    """The robot's learned proxy (``proxy_learning.KinematicProxy``).

    Raises:
        FileNotFoundError: No learned proxy for this robot; run
            ``python -m proxy_learning learn --robot <name>``.
    """
    path = proxy_path(robot.config.name)
    if not path.is_file():
        raise FileNotFoundError(f"no learned proxy {path}; run `python -m proxy_learning learn "
                                f"--robot {robot.config.name}`")
    from proxy_learning import KinematicProxy

    return KinematicProxy.load(path)


def log_likelihood_expression(proxy, effector_names: list[str], com: ca.SX,
                              rotations: list[ca.SX], positions: list[ca.SX],
                              active: list[ca.SX], mode: str) -> ca.SX:
    """CasADi expression of sum_i a_i log p_i (product) or the min form."""
    contacts = [(name, rotations[i], positions[i], active[i]) for i, name in enumerate(effector_names)
                if name in proxy.effectors]
    return proxy.casadi_log_likelihood(com, contacts, mode=mode)
