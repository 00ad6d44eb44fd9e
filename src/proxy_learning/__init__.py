"""Kinematic feasibility proxy (Carpentier & Mansard, T-RO 2018, Sec. III).

Off-line: sample whole-body configurations in which an effector can be in
contact, take the CoM in that effector's frame, fit a Gaussian mixture to it
(sized by KL to a KDE ground truth) and store it in config/proxies/<robot>.yaml.
On-line: −log p_i(c) per effector in contact, in numpy or as a CasADi
expression for the OCP.
"""

from .gmm import GaussianMixture, fit_gmm
from .kde import IsotropicKde
from .proxy import KinematicProxy

__all__ = ["GaussianMixture", "IsotropicKde", "KinematicProxy", "fit_gmm"]
