"""Estimated braking time, brake-start rule and the two-mode nominal controller.

Pure numpy, no ROS.  Paper equations: eq:est-braking, eq:stop-time,
eq:nomin-controller (and the Remark replacing ``sign`` by ``tanh(eps v)``).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = [
    "GO",
    "BRAKE",
    "STOP_FINISHED",
    "MODE_NAMES",
    "estimated_braking_time",
    "true_braking_time",
    "brake_start_reached",
    "nominal_control",
]

#: Nominal-controller modes (integers so that they travel in messages and arrays).
GO = 0
BRAKE = 1
STOP_FINISHED = 2
MODE_NAMES = {GO: "GO", BRAKE: "BRAKE", STOP_FINISHED: "STOP_FINISHED"}


def estimated_braking_time(v, accel_limit: float, kappa_low: float) -> float:
    """Estimated braking time ``t_hat_i^*`` of eq:est-braking.

    Per axis m (paper: ``v_m > 0``, ``u_m = -U``; the situation is symmetric in the
    sign of ``v_m`` so ``|v_m|`` is used)::

        t_hat_m = (1/kappa_low) * log((U/kappa_low + |v_m|) / (U/kappa_low))
                = log1p(kappa_low |v_m| / U) / kappa_low

    and ``t_hat = max(t_hat_x, t_hat_y)``.  Because ``log1p(k a)/k`` decreases in ``k``,
    using ``kappa_low <= kappa_i`` makes ``t_hat`` an upper bound of the true braking
    time under full braking (see ``true_braking_time``).  ``log1p`` keeps it accurate
    for small ``kappa_low |v| / U``; ``kappa_low = 0`` gives the frictionless ``|v|/U``.
    """
    vx, vy = abs(float(v[0])), abs(float(v[1]))
    vmax = vx if vx > vy else vy
    if kappa_low > 0.0:
        return math.log1p(kappa_low * vmax / accel_limit) / kappa_low
    return vmax / accel_limit


def true_braking_time(v, accel_limit: float, kappa: float) -> float:
    """Actual braking time ``t_i^*`` (the paper's un-implementable formula, with the true
    kappa): time for ``v' = -U sign(v) - kappa v`` to bring the slower-to-stop axis to 0.
    Used by tests only."""
    return estimated_braking_time(v, accel_limit, kappa)


def brake_start_reached(t: float, t_red: float, eta: float, t_hat: float) -> bool:
    """Brake-start rule of eq:stop-time.

    The paper defines ``t_s_k`` as the time in phase k at which
    ``t_r_k - t = eta_i * t_hat_i^*``.  On a sampled clock the equality is never hit
    exactly, so the rule is ``t_r_k - t <= eta_i * t_hat_i^*`` and ``t_s_k`` is the
    FIRST sample of phase k at which it holds (the latch lives in
    ``controller.Player``).  With ``t_red = inf`` (last phase) it never holds.
    """
    return (t_red - t) <= eta * t_hat


def nominal_control(
    mode: int,
    v,
    accel_limit: float,
    k_gain: float,
    brake_law: str = "tanh",
    tanh_eps: float = 100.0,
) -> np.ndarray:
    """Two-mode nominal controller ``u_i,n`` of eq:nomin-controller.

    GO (``t in [t_g_k, t_s_k)``): ``u_x = -k_i v_x``, ``u_y = U_i``.
    BRAKE (``t in [t_s_k, t_g_{k+1})``) and STOP_FINISHED (a robot past the finish line
    brakes to rest on both axes): ``u_m = -U_i sign(v_m)`` (``brake_law='sign'``) or
    ``u_m = -U_i tanh(eps v_m)`` (``brake_law='tanh'``, the paper's Remark against
    chattering).  ``u_n`` is not clipped to the box: the QP (eq:QP) does that.
    """
    U = accel_limit
    vx, vy = float(v[0]), float(v[1])
    if mode == GO:
        return np.array([-k_gain * vx, U])
    if brake_law == "sign":
        return np.array([-U * float(np.sign(vx)), -U * float(np.sign(vy))])
    if brake_law == "tanh":
        return np.array([-U * math.tanh(tanh_eps * vx), -U * math.tanh(tanh_eps * vy)])
    raise ValueError(f"brake_law = {brake_law!r}: expected 'sign' or 'tanh'")
