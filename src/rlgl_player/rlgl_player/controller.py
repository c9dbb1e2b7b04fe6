"""One player's controller: brake latch, nominal input, robust ECBF rows and the safety QP.

Pure Python/numpy, no ROS.  ``Player.act`` is the whole per-step computation of robot i
(the paper's ``u_i^*`` of eq:QP built from eq:nomin-controller, eq:first-const,
eq:second-const, h_ij,4 and eq:third-const).  The player never knows its own friction
``kappa_i``; only ``kappa_low`` and ``kappa_up``.

Modes
-----
- GO on ``[t_g_k, t_s_k)``; BRAKE on ``[t_s_k, t_g_{k+1})`` where ``t_s_k`` is the FIRST
  sample of phase k at which eq:stop-time holds (``t_r_k - t <= eta_i t_hat_i``), latched
  until the next green; the red part of a phase is always BRAKE.  In the last phase
  (``t_r = inf``) the rule never fires.
- STOP_FINISHED: a robot that has crossed the finish line (the world says
  ``finished=True``) brakes to rest on both axes with the brake law, under the same QP
  constraints.  (The paper does not say; going on at ``u_y = U_i`` would run it into the
  far wall at a speed the gamma = 5 ECBF cannot stop within ``U_i``.)

Neighbour filter
----------------
A pair/obstacle row is left out of this step's QP only when it is redundant over the whole
input box: ``share * b_ij >= U_i (|p_ij,x| + |p_ij,y|)`` (the maximum of ``-p_ij^T u`` over
the box).  Such a row holds for every admissible ``u``, so dropping it can never change
the QP's answer; rows are rebuilt from the new state at every step.  The filter is applied
inside ``SafetyQP.solve`` (to all rows, the own ones included); barrier VALUES are always
computed and reported for every neighbour.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from rlgl_doll.schedule import Schedule

from .barriers import pair_rows, playground_rows, velocity_rows
from .nominal import (BRAKE, GO, STOP_FINISHED, brake_start_reached,
                      estimated_braking_time, nominal_control)
from .qp import QPResult, SafetyQP

__all__ = ["PlayerParams", "Neighbours", "ControlResult", "Player", "GO", "BRAKE",
           "STOP_FINISHED"]


@dataclass(frozen=True)
class PlayerParams:
    """Everything robot i's controller knows (snake_case: these become ROS parameters).

    accel_limit = U_i, speed_limit = V_i, eta = eta_i (>= 1), radius = r0, d0 = collision
    distance, k_gain = k_i, gamma_* = gamma_i,1/2/3, kappa_low/kappa_up = friction bounds,
    width = L_x, length = L_y, finish_y = G_y, brake_law 'sign' | 'tanh', tanh_eps = eps,
    n_robots = N (sizes the QP for N-1 neighbour rows).
    """

    robot_id: int
    accel_limit: float
    speed_limit: float
    eta: float
    radius: float = 0.3
    d0: float = 0.4
    k_gain: float = 1.0
    gamma_playground: float = 5.0
    gamma_collision: float = 5.0
    gamma_velocity: float = 5.0
    kappa_low: float = 0.0141
    kappa_up: float = 0.2368
    width: float = 5.0
    length: float = 35.0
    finish_y: float = 25.0
    brake_law: str = "tanh"
    tanh_eps: float = 100.0
    n_robots: int = 22

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("brake_law",):
                continue
            val = getattr(self, f.name)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
                raise ValueError(f"PlayerParams.{f.name} = {val!r}: must be a finite number")
        positive = ("accel_limit", "speed_limit", "radius", "d0", "k_gain", "gamma_playground",
                    "gamma_collision", "gamma_velocity", "kappa_up", "width", "length",
                    "tanh_eps")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"PlayerParams.{name} = {getattr(self, name)!r}: must be > 0")
        if self.eta < 1:
            raise ValueError(f"PlayerParams.eta = {self.eta!r}: must be >= 1 (eq:stop-time)")
        if not 0 <= self.kappa_low <= self.kappa_up:
            raise ValueError(f"PlayerParams.kappa_low = {self.kappa_low!r}: must lie in "
                             f"[0, kappa_up = {self.kappa_up!r}]")
        if self.brake_law not in ("sign", "tanh"):
            raise ValueError(f"PlayerParams.brake_law = {self.brake_law!r}: 'sign' or 'tanh'")
        if int(self.n_robots) != self.n_robots or self.n_robots < 1:
            raise ValueError(f"PlayerParams.n_robots = {self.n_robots!r}: integer >= 1")


@dataclass
class Neighbours:
    """The other robots as robot i sees them: ids (n,), positions (n,2), velocities (n,2),
    accel_limits (n,) = U_j, obstacle (n,) bool (eliminated robots: static obstacles)."""

    ids: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accel_limits: np.ndarray
    obstacle: np.ndarray

    @classmethod
    def empty(cls) -> "Neighbours":
        return cls(np.zeros(0, dtype=int), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0),
                   np.zeros(0, dtype=bool))


@dataclass
class ControlResult:
    """Everything one ``act`` produced.

    u: applied input (2,); u_nominal (2,); mode GO/BRAKE/STOP_FINISHED; phase_k, green: the
    schedule phase acted on; t_hat: estimated braking time (eq:est-braking); qp: QPResult
    (status, applied, iterations, solve_time, ...); h1 (h1_x, h1_y), h3 (h3_x, h3_y);
    pair_ids, pair_h (h_ij,2 or h_ij,4 per neighbour), pair_obstacle (bool); h2_min
    (over non-obstacle neighbours, inf if none), h4_min (over obstacles, inf if none).
    """

    u: np.ndarray
    u_nominal: np.ndarray
    mode: int
    phase_k: int
    green: bool
    t_hat: float
    qp: QPResult
    h1: np.ndarray
    h3: np.ndarray
    pair_ids: np.ndarray
    pair_h: np.ndarray
    pair_obstacle: np.ndarray
    h2_min: float
    h4_min: float

    @property
    def status(self) -> int:
        return self.qp.status


class Player:
    """Controller of one robot; holds the brake latch and the persistent SafetyQP."""

    def __init__(self, params: PlayerParams, schedule: Schedule, qp_settings: dict | None = None):
        self.params = params
        self.schedule = schedule
        self.qp = SafetyQP(params.accel_limit, 4 + max(int(params.n_robots) - 1, 0),
                           settings=qp_settings)
        self._latched_phase = 0  # phase k whose brake latch has fired (0: none)
        n = 4 + max(int(params.n_robots) - 1, 0)
        self._A = np.zeros((n, 2))
        self._b = np.full(n, np.inf)

    def reset(self) -> None:
        self._latched_phase = 0

    def mode_at(self, t: float, velocity, finished: bool):
        """(mode, phase, t_hat): the nominal-controller mode of eq:nomin-controller."""
        P = self.params
        phase = self.schedule.phase_at(t)
        t_hat = estimated_braking_time(velocity, P.accel_limit, P.kappa_low)
        if finished:
            return STOP_FINISHED, phase, t_hat
        if not phase.green or self._latched_phase == phase.k:
            return BRAKE, phase, t_hat
        if brake_start_reached(t, self.schedule.red[phase.k - 1], P.eta, t_hat):
            self._latched_phase = phase.k
            return BRAKE, phase, t_hat
        return GO, phase, t_hat

    def act(self, t: float, position, velocity, finished: bool,
            neighbours: Neighbours | None = None) -> ControlResult:
        P = self.params
        if neighbours is None:
            neighbours = Neighbours.empty()
        p = np.asarray(position, dtype=float)
        v = np.asarray(velocity, dtype=float)
        mode, phase, t_hat = self.mode_at(t, v, finished)
        u_n = nominal_control(mode, v, P.accel_limit, P.k_gain, P.brake_law, P.tanh_eps)

        h1, _, a1, b1 = playground_rows(p, v, P.width, P.length, P.radius,
                                        P.gamma_playground, P.kappa_up)
        h3, a3, b3 = velocity_rows(v, P.speed_limit, P.gamma_velocity, P.kappa_low)
        n = len(neighbours.ids)
        if 4 + n > self._A.shape[0]:
            raise ValueError(f"robot {P.robot_id}: {n} neighbours but n_robots = {P.n_robots}")
        A, b = self._A, self._b
        A[:] = 0.0
        b[:] = np.inf
        A[0, 0], A[1, 1], A[2, 0], A[3, 1] = a1[0], a1[1], a3[0], a3[1]
        b[0:2] = b1
        b[2:4] = b3
        obst = np.asarray(neighbours.obstacle, dtype=bool)
        if n:
            hp, _, Ap, bp = pair_rows(p, v, P.accel_limit, neighbours.positions,
                                      neighbours.velocities, neighbours.accel_limits, obst,
                                      P.d0, P.gamma_collision, P.kappa_low, P.kappa_up)
            A[4:4 + n] = Ap
            b[4:4 + n] = bp
            h2_min = float(hp[~obst].min(initial=np.inf))
            h4_min = float(hp[obst].min(initial=np.inf))
        else:
            hp = np.zeros(0)
            h2_min = h4_min = math.inf
        fallback = -P.accel_limit * np.sign(v)  # maximum braking
        res = self.qp.solve(u_n, A[:4 + n], b[:4 + n], fallback_u=fallback)
        return ControlResult(u=res.u, u_nominal=u_n, mode=mode, phase_k=phase.k,
                             green=phase.green, t_hat=t_hat, qp=res, h1=h1, h3=h3,
                             pair_ids=np.asarray(neighbours.ids), pair_h=hp,
                             pair_obstacle=obst, h2_min=h2_min, h4_min=h4_min)
