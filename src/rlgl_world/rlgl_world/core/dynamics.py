"""Exact zero-order-hold integration of the robot model eq:robot, with the coefficients of
``rlgl_player.model`` (the model every player knows; its docstring derives them)."""

from __future__ import annotations

import numpy as np
from numba import njit

from rlgl_player.model import zoh_coefficients

__all__ = ['step_live', 'zoh_coefficients', 'zoh_step']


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


@njit(cache=True)
def step_live(p, v, u, accel_limits, live, decay, phi1, phi2):
    """The world's step of eq:robot for N robots, compiled: ``zoh_step`` of the live robots
    (live (N,) bool) with u clipped to each one's box ``|u_m| <= accel_limits`` (as np.clip:
    NaN stays NaN); the others keep their position, at rest. decay, phi1, phi2 (N,): the
    coefficients of ``zoh_coefficients``. New (p, v) arrays, the same bits as the numpy
    expressions (tests/test_core_dynamics.py): in numpy the step cost the world about 20 us at
    N = 22, in a dozen small array operations."""
    p_new = np.empty_like(p)
    v_new = np.empty_like(v)
    for i in range(len(p)):
        U = accel_limits[i]
        for m in range(2):
            if live[i]:
                um = u[i, m]
                if um < -U:
                    um = -U
                elif um > U:
                    um = U
                p_new[i, m] = p[i, m] + phi1[i] * v[i, m] + phi2[i] * um
                v_new[i, m] = decay[i] * v[i, m] + phi1[i] * um
            else:
                p_new[i, m] = p[i, m]
                v_new[i, m] = 0.0
    return p_new, v_new
