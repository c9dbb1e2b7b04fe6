"""Exact zero-order-hold integration of the robot model eq:robot, with the coefficients of
``rlgl_player.model`` (the model every player knows; its docstring derives them)."""

from __future__ import annotations

import numpy as np

from rlgl_player.model import zoh_coefficients

__all__ = ['zoh_coefficients', 'zoh_step']


def zoh_step(p, v, u, kappa, dt: float, coefficients=None):
    """One exact ZOH step of eq:robot for N robots: p, v, u (N, 2), kappa (N,) or scalar.
    Returns new (p, v) arrays. coefficients: ``zoh_coefficients(kappa, dt)``, if the caller
    keeps them (the world's kappas and dt never change: a quarter of its step at N = 22)."""
    p = np.asarray(p, dtype=float)
    v = np.asarray(v, dtype=float)
    u = np.asarray(u, dtype=float)
    decay, phi1, phi2 = zoh_coefficients(kappa, dt) if coefficients is None else coefficients
    if np.ndim(decay) == 1:
        decay, phi1, phi2 = decay[:, None], phi1[:, None], phi2[:, None]
    return p + phi1 * v + phi2 * u, decay * v + phi1 * u
