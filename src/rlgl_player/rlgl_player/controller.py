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
- FINISHED robots (the world says ``finished=True``; the paper does not say what they do:
  going on at ``u_y = U_i`` would run them into the far wall at a speed the gamma = 5 ECBF
  cannot stop within ``U_i``), by ``PlayerParams.finished_policy``:

  * ``'slot'`` (default), mode RUN_OUT: the robot runs out to a parking slot of
    ``nominal.slot_grid`` and parks there, staying a neighbour of everyone.  Stages,
    latched in order: GO (``u_y = U_i``) until ``nominal.runout_brake_reached``
    (the kappa_low braking distance plus two control periods of travel reaches the slot's
    y), then BRAKE (the brake law on y) until ``|v_y| < CREEP_SPEED``, then
    CREEP (PD to the slot's y); ``u_x`` is a PD to the slot's column throughout.
    The slot is chosen DECENTRALIZED from public observations only: every ``act`` records
    the robots seen FINISHED (``Crowd.finished``, itself included) the first time they are
    seen so, with ``t`` and their x then;
    ``nominal.assign_slots`` orders them by ``(t, id)`` and gives each the free column of
    its row nearest to its x.  Every player sees the same states, so all compute the same
    assignment (a player must see every state from the first finish on: one started later,
    or ``reset``, would miss earlier finishers).
  * ``'brake'``, mode STOP_FINISHED: brake to rest on both axes with the brake law right
    after the line (the crowd it forms there is hit by later arrivals: infeasible QPs and
    negative barriers in the paper scenario).

  All of them under the same QP constraints.

Neighbour filter
----------------
A pair/obstacle row is left out of this step's QP only when it is redundant over the whole
input box: ``share * b_ij >= U_i (|p_ij,x| + |p_ij,y|)`` (the maximum of ``-p_ij^T u`` over
the box).  Such a row holds for every admissible ``u``, so dropping it can never change
the QP's answer; rows are rebuilt from the new state at every step.  The filter is applied
by ``qp.prepare_rows``, which ``step_rows`` ends with (to all rows, the own ones included).

Candidate neighbours (exact): a row can only be kept if ``d_ij <= R_i`` with
``R_i = d0 + (c + sqrt(2) (U_i + U_max)) / gamma^2``, ``c = s (2 kappa_up + (kappa_up -
kappa_low) + 4 gamma)``, ``s`` the largest speed in the crowd and ``U_max`` the largest
accel limit (``candidate_radius_of``): beyond it ``b_ij >= d [gamma^2 (d - d0) - c]`` (every
velocity term bounded by ``d s``, the tangential term ``|v_ij|^2 - (p_ij^T v_ij / d)^2``
dropped as >= 0) exceeds ``U_i sqrt(2) d / share >= U_i |p_ij|_1 / share``.  Rows are
computed only for neighbours within ``R_i + 1`` m (the metre keeps rounding at the border
from deciding anything), so a step costs O(N) for the distances and O(candidates) for
the rows, and gives the same rows and answers as computing every neighbour (a property
test in tests/test_core_barriers.py holds every row beyond R_i redundant).  h2_min and
h4_min are still taken over every neighbour.  The QP's row layout is fixed: slot 4 + k for
the k-th other robot in the crowd's order.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from rlgl_doll.schedule import Schedule

from . import braking
from .barriers import pair_row, playground_axis, velocity_axis
from .nominal import (
    CREEP_SPEED,
    Mode,
    RunOutStage,
    assign_slots,
    brake_start_reached,
    estimated_braking_distance,
    estimated_braking_time,
    nominal_control,
    runout_brake_reached,
    runout_control,
)
from .params import PlayerParams
from .qp import QPResult, RowBuffers, SafetyQP, pairs_in_qp, prepare_rows

__all__ = ['Crowd', 'ControlResult', 'Player', 'candidate_radius_of', 'compile_step']

_compiled = set()  # the barrier families whose kernels compile_step has compiled in this process


@njit(cache=True)
def _crowd_stats(vx, vy, accel_limits, obstacle, finished):
    """(largest speed, largest accel limit, finished robots that are not obstacles)."""
    speed2, accel, n_finished = 0.0, 0.0, 0
    for j in range(len(vx)):
        speed2 = max(speed2, vx[j] * vx[j] + vy[j] * vy[j])
        accel = max(accel, accel_limits[j])
        n_finished += finished[j] and not obstacle[j]
    return np.sqrt(speed2), accel, n_finished


@dataclass(frozen=True)
class Crowd:
    """Every robot at one step, as the world's state gives them: ids, x, y, vx, vy (N,),
    accel_limits (N,) = U_j, obstacle (N,) bool (eliminated robots: static obstacles),
    finished (N,) bool (status FINISHED: they pick parking slots, and stay ordinary pair
    neighbours), faulted (N,) bool (status FAULT: moving obstacles that do not cooperate;
    default none).  Built once per step and shared by every player that acts on it."""

    ids: np.ndarray
    x: np.ndarray
    y: np.ndarray
    vx: np.ndarray
    vy: np.ndarray
    accel_limits: np.ndarray
    obstacle: np.ndarray
    finished: np.ndarray
    faulted: np.ndarray = None
    speed_max: float = field(init=False)
    accel_max: float = field(init=False)
    n_finished: int = field(init=False)
    # what the step kernels take: ids, kinematics (5, N) = x, y, vx, vy, accel_limits, and
    # masks (2, N) = obstacle, faulted (blocks: a compiled call costs about 80 ns an array)
    arrays: tuple = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.faulted is None:
            object.__setattr__(self, 'faulted', np.zeros(len(self.ids), dtype=np.bool_))
        lengths = {
            len(a)
            for a in (self.ids, self.x, self.y, self.vx, self.vy, self.accel_limits)
            + (self.obstacle, self.finished, self.faulted)
        }
        if len(lengths) > 1:
            raise ValueError(f'crowd: arrays of different lengths {sorted(lengths)}')
        # np.array, not np.stack: 1.5 against 9.4 us
        kinematics = np.array((self.x, self.y, self.vx, self.vy, self.accel_limits), dtype=float)
        masks = np.array((self.obstacle, self.faulted), dtype=np.bool_)
        object.__setattr__(self, 'arrays', (self.ids, kinematics, masks))
        stats = _crowd_stats(self.vx, self.vy, self.accel_limits, self.obstacle, self.finished)
        for name, value in zip(('speed_max', 'accel_max', 'n_finished'), stats, strict=True):
            object.__setattr__(self, name, value)

    @classmethod
    def of(
        cls, ids, positions, velocities, accel_limits, obstacle=None, finished=None, faulted=None
    ) -> Crowd:
        """From (N, 2) positions and velocities; masks default to all False."""
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        velocities = np.asarray(velocities, dtype=float).reshape(-1, 2)
        n = len(positions)
        none = np.zeros(n, dtype=bool)
        return cls(
            np.asarray(ids, dtype=int),
            positions[:, 0].copy(),
            positions[:, 1].copy(),
            velocities[:, 0].copy(),
            velocities[:, 1].copy(),
            np.asarray(accel_limits, dtype=float),
            none if obstacle is None else np.asarray(obstacle, dtype=bool),
            none if finished is None else np.asarray(finished, dtype=bool),
            none if faulted is None else np.asarray(faulted, dtype=bool),
        )


@njit(cache=True)
def candidate_radius_of(
    accel_limit, d0, gamma_collision, kappa_low, kappa_up, speed_max, accel_max
) -> float:
    """``R_i`` of the module docstring, from the crowd's largest speed and accel limit."""
    c = speed_max * (2.0 * kappa_up + (kappa_up - kappa_low) + 4.0 * gamma_collision)
    reach = (c + math.sqrt(2.0) * (accel_limit + accel_max)) / (gamma_collision * gamma_collision)
    return d0 + reach


@dataclass(slots=True)
class ControlResult:
    """Everything one ``act`` produced.

    u: applied input (2,); u_nominal (2,); mode (a Mode); phase_k, green: the
    schedule phase acted on; t_hat: estimated braking time (eq:est-braking); qp: QPResult
    (status, applied, iterations, solve_time, ...); h1 (h1_x, h1_y), h3 (h3_x, h3_y);
    pair_ids, pair_h (h_ij,2 or h_ij,4), pair_obstacle (bool) of the neighbours whose rows
    entered the QP; h2_min (over every non-obstacle neighbour, inf if none), h4_min (over
    every obstacle, inf if none);
    slot: the parking slot (``nominal.Slot``) in RUN_OUT, else None; runout_stage:
    a RunOutStage in RUN_OUT, else -1.
    """

    u: np.ndarray
    u_nominal: np.ndarray
    mode: int
    phase_k: int
    green: bool
    t_hat: float
    qp: QPResult
    h1: tuple
    h3: tuple
    pair_ids: np.ndarray
    pair_h: np.ndarray
    pair_obstacle: np.ndarray
    h2_min: float
    h4_min: float
    slot: object = None
    runout_stage: int = -1

    @property
    def status(self) -> int:
        return self.qp.status


@njit(cache=True, error_model='numpy')
def step_rows(
    i, ids, kinematics, masks, constants, speed_max, accel_max, u0, u1, values, indices, flags
):
    """Every row of robot i's QP at this step, into the row buffers (``qp.RowBuffers``' blocks
    values, indices, flags): own rows in slots 0-3, then the pair and obstacle rows of the
    neighbours within ``candidate_radius_of`` + 1 m (slot 4 + k for the k-th other robot), then
    ``qp.prepare_rows`` (the redundancy filter, normalisation and the clipped nominal input
    (u0, u1)'s worst violation) and ``qp.pairs_in_qp``. The crowd comes as ``Crowd.arrays``,
    the player's constants in the order of ``Player``. Returns ``(h1_x, h1_y, h3_x, h3_y,
    h2_min, h4_min, rows built, rows kept, worst, pairs kept)``; h2_min over every cooperating
    neighbour, h4_min over every obstacle (eliminated, or faulted and moving)."""
    x, y, vx, vy, accel_limits = kinematics
    obstacle, faulted = masks
    accel_limit, speed_limit, width, length, radius, d0 = constants[:6]
    gamma_playground, gamma_collision, gamma_velocity, kappa_low, kappa_up = constants[6:11]
    ax, ay, b, out_ax, out_ay, out_b, pair_h, pair_out_h = values
    slots, out_slots, pair_index, pair_out_ids = indices
    kept, pair_out_obstacle = flags
    reach = candidate_radius_of(
        accel_limit, d0, gamma_collision, kappa_low, kappa_up, speed_max, accel_max
    ) + 1.0  # fmt: skip
    reach2 = reach * reach
    px, py, pvx, pvy = x[i], y[i], vx[i], vy[i]
    h1x, _, a1x, b1x = playground_axis(px, pvx, width, radius, gamma_playground, kappa_up)
    h1y, _, a1y, b1y = playground_axis(py, pvy, length, radius, gamma_playground, kappa_up)
    h3x, a3x, b3x = velocity_axis(pvx, speed_limit, gamma_velocity, kappa_low)
    h3y, a3y, b3y = velocity_axis(pvy, speed_limit, gamma_velocity, kappa_low)
    slots[0], ax[0], ay[0], b[0] = 0, a1x, 0.0, b1x
    slots[1], ax[1], ay[1], b[1] = 1, 0.0, a1y, b1y
    slots[2], ax[2], ay[2], b[2] = 2, a3x, 0.0, b3x
    slots[3], ax[3], ay[3], b[3] = 3, 0.0, a3y, b3y
    n = 4
    d2_live = np.inf
    d2_obstacle = np.inf
    for j in range(len(x)):
        if j == i:
            continue
        dx = px - x[j]
        dy = py - y[j]
        d2 = dx * dx + dy * dy
        if obstacle[j] or faulted[j]:
            d2_obstacle = min(d2_obstacle, d2)
        else:
            d2_live = min(d2_live, d2)
        if d2 <= reach2:
            h, _, rax, ray, rb = pair_row(
                px,
                py,
                pvx,
                pvy,
                accel_limit,
                x[j],
                y[j],
                vx[j],
                vy[j],
                accel_limits[j],
                obstacle[j],
                d0,
                gamma_collision,
                kappa_low,
                kappa_up,
                faulted[j],
            )
            slots[n], ax[n], ay[n], b[n] = 4 + j - (1 if j > i else 0), rax, ray, rb
            pair_index[n - 4], pair_h[n - 4] = j, h
            n += 1
    k, worst = prepare_rows(
        slots, ax, ay, b, n, accel_limit, u0, u1, kept, out_slots, out_ax, out_ay, out_b
    )
    h2_min, h4_min = np.sqrt(d2_live) - d0, np.sqrt(d2_obstacle) - d0
    m = pairs_in_qp(
        kept, n, pair_index, pair_h, ids, obstacle, faulted, pair_out_ids, pair_out_h,
        pair_out_obstacle,
    )  # fmt: skip
    return h1x, h1y, h3x, h3y, h2_min, h4_min, n, k, worst, m


def compile_step(barrier: str = 'paper') -> None:
    """Compile (or load from numba's cache) the step's kernels of a barrier family now: the first
    act of a process would otherwise take about a second, long enough to miss a world's step
    deadline."""
    SafetyQP(1.0, 4).solve((1.0, 0.0), [[1.0, 0.0]], [-0.5])  # the kernels of an OSQP act
    crowd = Crowd.of([1, 2], [[1.0, 1.0], [2.0, 2.0]], np.zeros((2, 2)), [0.3, 0.3])
    estimated_braking_distance(1.0, 0.3, 0.0141)  # the run-out's, compiled
    blocks = RowBuffers(4 + 1 + 4).blocks
    if barrier == 'braking':
        constants = (0.3, 2.0, 5.0, 35.0, 0.3, 0.65, 5.0, 5.0, 5.0, 0.0141, 0.9, 0.5, 100.0)
        constants += (0.01, 5e-5, 0.01, 0.01, 5e-5, 2e-3, 1e-4)
        braking.step_rows(
            0, *crowd.arrays, np.array(constants), braking.DIRECTIONS, 0.0, 0.0, *blocks
        )
        braking.backup_braking(0.0, 0.0, 0.3, -np.inf, np.inf, -np.inf, np.inf)
        return
    constants = np.array((0.3, 2.0, 5.0, 35.0, 0.3, 0.4, 5.0, 5.0, 5.0, 0.0141, 0.2368))
    step_rows(0, *crowd.arrays, constants, 0.0, 0.3, 0.0, 0.0, *blocks)


class Player:
    """Controller of one robot; holds the brake latch, the run-out latches, the finish
    record (for the slot assignment) and the persistent SafetyQP."""

    def __init__(self, params: PlayerParams, schedule: Schedule, qp_settings: dict | None = None):
        self.params = params
        self.schedule = schedule
        self.braking = params.barrier == 'braking'
        n = 4 + max(int(params.n_robots) - 1, 0)  # playground 2, velocity 2, one per other robot
        if self.braking:
            n += 4  # the guards of braking.py (B11): x upper, x lower, y upper, y lower
        self.qp = SafetyQP(
            params.accel_limit,
            n,
            settings=qp_settings,
            policy='minimax' if self.braking else 'soft',
        )
        P = params
        # step_rows' constants, in the order the kernel reads them
        if self.braking:
            self._sampled = braking.sampled_data(P.dt, P.kappa_low, P.kappa_up)
            self._constants = np.array(
                (
                    P.accel_limit,
                    P.speed_limit,
                    P.width,
                    P.length,
                    P.radius,
                    P.collision_distance,
                    P.gamma_playground,
                    P.gamma_collision,
                    P.gamma_velocity,
                    P.kappa_low,
                    braking.BETA,
                    braking.THETA,
                    self._sampled.r,
                    self._sampled.phi1_up,
                    self._sampled.phi2_low,
                    P.dt,
                    self._sampled.phi1_low,
                    self._sampled.phi2_up,
                    braking.GUARD_BAND,
                    braking.GUARD_SLACK,
                ),
                dtype=float,
            )
        else:
            self._constants = np.array(
                (
                    P.accel_limit,
                    P.speed_limit,
                    P.width,
                    P.length,
                    P.radius,
                    P.d0,
                    P.gamma_playground,
                    P.gamma_collision,
                    P.gamma_velocity,
                    P.kappa_low,
                    P.kappa_up,
                ),
                dtype=float,
            )
        self._grid = params.slot_grid() if params.finished_policy == 'slot' else None
        if params.barrier not in _compiled:
            compile_step(params.barrier)
            _compiled.add(params.barrier)
        self.reset()

    def reset(self) -> None:
        self._latched_phase = 0  # phase k whose brake latch has fired (0: none)
        self.finish_record: dict[int, tuple[float, float]] = {}  # id -> (t first seen, x)
        self._finished_seen = 0  # Crowd.n_finished when the record was last brought up to date
        self.slot = None
        self.runout_stage = RunOutStage.GO

    def observe_finished(self, t: float, crowd: Crowd) -> None:
        """Record the robots seen FINISHED for the first time at ``t`` (with their x); eliminated
        robots never count."""
        if crowd.n_finished == self._finished_seen:
            return  # nobody finished since the last look
        self._finished_seen = crowd.n_finished
        rec = self.finish_record
        for j in np.flatnonzero(crowd.finished & ~crowd.obstacle):
            rid = int(crowd.ids[j])
            if rid not in rec:
                rec[rid] = (float(t), float(crowd.x[j]))

    def slot_assignment(self) -> dict:
        """{robot id: Slot} from this player's finish record (``nominal.assign_slots``)."""
        return assign_slots(
            ((t, rid, x) for rid, (t, x) in self.finish_record.items()), self._grid
        )

    def mode_at(self, t: float, velocity, finished: bool):
        """(mode, phase, t_hat): the nominal-controller mode of eq:nomin-controller."""
        P = self.params
        phase = self.schedule.phase_at(t)
        t_hat = estimated_braking_time(velocity, P.accel_limit, P.kappa_low)
        if finished:
            return (
                (Mode.RUN_OUT if P.finished_policy == 'slot' else Mode.STOP_FINISHED),
                phase,
                t_hat,
            )
        if not phase.green or self._latched_phase == phase.k:
            return Mode.BRAKE, phase, t_hat
        if brake_start_reached(t, self.schedule.red[phase.k - 1], P.eta, t_hat):
            self._latched_phase = phase.k
            return Mode.BRAKE, phase, t_hat
        return Mode.GO, phase, t_hat

    def act(self, t: float, crowd: Crowd, i: int) -> ControlResult:
        """u_i^* of eq:QP for robot ``crowd.ids[i]`` at time t (the whole step of one robot)."""
        P = self.params
        if len(crowd.ids) > P.n_robots:
            raise ValueError(
                f'robot {P.robot_id}: {len(crowd.ids)} robots but n_robots = {P.n_robots}'
            )
        vx, vy = float(crowd.vx[i]), float(crowd.vy[i])
        finished = bool(crowd.finished[i])
        if self._grid is not None:
            self.observe_finished(t, crowd)
        mode, phase, t_hat = self.mode_at(t, (vx, vy), finished)
        if mode == Mode.RUN_OUT:
            u_n = self._runout_nominal((float(crowd.x[i]), float(crowd.y[i])), (vx, vy))
        else:
            u_n = nominal_control(mode, (vx, vy), P.accel_limit, P.k_gain, P.brake_law, P.tanh_eps)
        U, rows = P.accel_limit, self.qp.rows
        un0, un1 = u_n.tolist()  # Python floats: clipped faster than numpy scalars
        u0, u1 = min(max(un0, -U), U), min(max(un1, -U), U)  # as np.clip
        if self.braking:
            h1x, h1y, h3x, h3y, h2_min, h4_min, n, k, worst, m, *guards = braking.step_rows(
                i, *crowd.arrays, self._constants, braking.DIRECTIONS, u0, u1, *rows.blocks
            )
            # fallback, should even stage 3 fail: the sampled-data backup braking (B6, B11)
            fallback = braking.backup_braking(vx, vy, U, *guards)
        else:
            h1x, h1y, h3x, h3y, h2_min, h4_min, n, k, worst, m = step_rows(
                i,
                *crowd.arrays,
                self._constants,
                crowd.speed_max,
                crowd.accel_max,
                u0,
                u1,
                *rows.blocks,
            )
            # fallback, should OSQP fail even on its soft stage: maximum braking -U sign(v)
            needed = worst > 0.0 or not self.qp.shortcut_nominal
            fallback = (-U * np.sign(vx), -U * np.sign(vy)) if needed else None
        pair_ids, pair_h, pair_obstacle = rows.pairs(m)
        res = self.qp.solve_prepared(u_n, np.array([u0, u1]), n, k, worst, fallback_u=fallback)
        if self.braking and np.isfinite(guards).any():
            # the exact guards (B11): the QP's slack is for OSQP only
            lo_x, hi_x, lo_y, hi_y = guards
            u = np.array(
                [braking.guarded(res.u[0], lo_x, hi_x), braking.guarded(res.u[1], lo_y, hi_y)]
            )
            if not np.array_equal(u, res.u):
                res = dataclasses.replace(res, u=u)
        run_out = mode == Mode.RUN_OUT
        # positional, in the order of the fields: keywords cost 0.5 us of the act's 6
        return ControlResult(
            res.u,
            u_n,
            mode,
            phase.k,
            phase.green,
            t_hat,
            res,
            (h1x, h1y),
            (h3x, h3y),
            pair_ids,
            pair_h,
            pair_obstacle,
            float(h2_min),
            float(h4_min),
            self.slot if run_out else None,
            self.runout_stage if run_out else -1,
        )

    def _runout_nominal(self, p, v) -> np.ndarray:
        """RUN_OUT: fix the slot on the first finished act, advance the latched stages, and
        return the run-out input (``nominal.runout_control``)."""
        P = self.params
        if self.slot is None:
            self.slot = self.slot_assignment()[int(P.robot_id)]
        y_s = self.slot.y
        if self.runout_stage == RunOutStage.GO and runout_brake_reached(
            p[1], v[1], y_s, P.accel_limit, P.kappa_low, 2.0 * P.dt
        ):
            self.runout_stage = RunOutStage.BRAKE
        if self.runout_stage == RunOutStage.BRAKE and abs(v[1]) < CREEP_SPEED:
            self.runout_stage = RunOutStage.CREEP
        return runout_control(
            self.runout_stage, p, v, (self.slot.x, y_s), P.accel_limit, P.brake_law, P.tanh_eps
        )
