"""Controllers of the paper: online self-constructing FNN adaptive controller and PD baseline.

Public API::

    from controllers import PDController, AdaptiveFNNController, FNN
    ctrl = AdaptiveFNNController()          # the paper's settings for the default vehicle
    tau = ctrl.step(t, eta, nu, eta_d, eta_d_dot, eta_d_ddot)
    ctrl.diagnostics()                      # tau_pd, f_hat, alpha, s, b_norm, n_rules, ...

Kinematics (J, J_inv, J_dot) are in :mod:`controllers.kinematics`.
"""

from controllers.adaptive import INPUT_SCALES, AdaptiveConfig, AdaptiveFNNController
from controllers.errors import ConfigError, ControllerError, MeasurementError
from controllers.fnn import FNN, FNNConfig, LearnResult
from controllers.pd import PDConfig, PDController

__all__ = [
    "AdaptiveConfig",
    "AdaptiveFNNController",
    "ConfigError",
    "ControllerError",
    "FNN",
    "FNNConfig",
    "INPUT_SCALES",
    "LearnResult",
    "MeasurementError",
    "PDConfig",
    "PDController",
]
