"""The summary of a game, one code path for `./rlgl sim`, `./rlgl analyze` and the end of
`./rlgl run`: the same game gives the same numbers in all three.

Everything is recomputed from the ground truth (positions, velocities, status of every state)
and the scenario (r0, d0, L_x, L_y, V_i, gammas); of the players' commands only the QP outcomes
are used. ``SummaryBuilder`` takes states in order, a chunk at a time (the world node feeds it
one state per step, ``summarize`` a whole Trajectory), so memory does not grow with N^2 times
the game's length. ``StateBarriers`` defines every value as arrays; the summary takes the pairs'
(h2, h4, distances, overlaps) in one compiled pass, ``pair_minima``, held to those arrays bit
for bit, and looks in the arrays of one state only for the pairs that hold a new minimum.

Barrier values are those of the game's barrier family (``Scenario.barrier``), the definitions
its players use and report in their Commands, so each family is judged by its own certificate;
the common yardstick of both is geometric (disk overlaps, exits and the closest approach, below).
In the paper's family (rlgl_player.barriers), per recorded state s:

- h1 per axis (eq:CBF1, 1.1 r0 margin) and h3 per axis (eq:CBF3) of every robot that is not
  ELIMINATED at s (an eliminated robot's own h1/h3 are left out from the state that
  carries its elimination on: it no longer acts, the world froze it);
- h2 = d_ij - d0 for every pair of robots neither of which is ELIMINATED at s (PLAYING and
  FINISHED robots alike: finished robots still drive, brake and avoid);
- h4 = d_ij - d0 between a robot i that is not ELIMINATED and an ELIMINATED one j (a static
  obstacle).
In the braking family (rlgl_player.braking, docs/braking_barrier.md) the same sets of robots
and pairs carry that family's barriers instead: h1 per axis is the smaller of the two wall
barriers (B8), h2 the pair barrier H (B3) and h4 the same against a dead (static) or faulted
(moving) robot (B9), recomputed with ``braking.crowd_walls`` and ``crowd_pairs``; h3 is the
paper's in both.
A player's Command for state s reports exactly these: h1_x, h1_y, h3_x, h3_y and the minima
h2_min = min_j h2_ij, h4_min = min_j h4_ij (inf when there is no such neighbour).

The minima of the summary are taken over EVERY recorded state, including the last one (the
final game_over state, which no player answers, is a state of the trajectory too).
`violations` counts states at which any of these values is below -1e-9 (VIOLATION_TOL).

`exits` counts states at which some disk is not wholly inside the walls (its centre closer
than r0 to one). `overlaps` counts recorded states at which at least one pair of disks
overlaps: two robots, whatever their status (a dead robot is still a disk on the field),
whose centres are closer than 2 r0. The certificate does not forbid it when d0 < 2 r0 (the
paper's d0 = 0.4 < 0.6), so it is reported apart from the barrier values, with the
pair-state count, the distinct pairs and the closest approach.

QP outcomes are counted over the commands answering states that were integrated, i.e.
every recorded state but the last one (in a complete bag the last one is the game_over
state, which players do not answer; in a cut-off bag nobody knows whether the world
integrated its last recorded state). `unanswered` counts (state, robot) slots of those
states where a robot that was not eliminated has no recorded command.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numba import njit

from rlgl_player import braking
from rlgl_player.barriers import playground_rows, velocity_rows
from rlgl_player.qp import QPStatus

from .referee import Status, VerdictKind
from .scenario import Scenario
from .trajectory import Trajectory

__all__ = [
    'SummaryBuilder',
    'chunk_states',
    'StateMinima',
    'summarize',
    'format_summary',
    'robot_barriers',
    'accel_limits_of',
    'VIOLATION_TOL',
]

#: A barrier value below -VIOLATION_TOL counts as a violation of the certificate.
VIOLATION_TOL = 1e-9
#: Pair entries (states x N x N) of a chunk: about 32 MB of float64 where StateBarriers' arrays
#: are made of a whole chunk (robot_barriers); the summary's pass keeps none.
CHUNK_ENTRIES = 4_000_000


@dataclass(frozen=True)
class StateMinima:
    """The smallest values of each of C states, (C,) arrays, inf where there is no such value:
    h1 and h3 over both axes of the robots not ELIMINATED, h2 and h4 over their pairs, and the
    centre distance of any two robots (what /world/stats carries per step)."""

    h1: np.ndarray
    h2: np.ndarray
    h3: np.ndarray
    h4: np.ndarray
    distance: np.ndarray


def _smallest_per_state(values: np.ndarray) -> np.ndarray:
    """The smallest value of each state, NaN left out (inf for none): fmin passes NaN over."""
    return np.fmin.reduce(values.reshape(len(values), -1), axis=1, initial=np.inf)


#: Rows of ``pair_minima``'s (3, C) minima and (2, C) flags.
H2, H4, DISTANCE = 0, 1, 2


@njit(cache=True)
def pair_minima(
    braking_family, ids, x, y, vx, vy, accel_limits, acts, dead, d0, ds, radius, kappa_low, grid
):
    """What the summary keeps of the pairs of C states of N robots, in one pass over each pair
    and without StateBarriers' (C, N, N) arrays: the same values, compared the same way
    (tests/test_core_stats.py holds them to StateBarriers).

    ``x, y, vx, vy, acts, dead`` (C, N) as for ``braking.crowd_pairs``; d0 the paper family's
    collision distance, ds the braking family's. Returns ``(lowest, finite, below, close,
    ever_close)``: per state (rows H2, H4, DISTANCE) the smallest h2 over pairs that both act,
    h4 from a robot that acts to one that does not, and centre distance over all pairs, NaN left
    out (``lowest``, what /world/stats carries) and over finite values only (``finite``), inf
    where there is none; ``below`` (rows H2, H4) whether one is below -VIOLATION_TOL; ``close``
    how many pairs of disks overlap (centres closer than 2 r0), and ``ever_close[i, j]`` (i < j)
    whether robots i and j did at some state."""
    C, N = x.shape
    lowest = np.full((3, C), np.inf)
    finite = np.full((3, C), np.inf)
    below = np.zeros((2, C), np.bool_)
    close = np.zeros(C, np.int64)
    ever_close = np.zeros((N, N), np.bool_)
    overlap = 2.0 * radius
    for s in range(C):
        low = np.full(3, np.inf)  # this state's rows until its end
        fin = np.full(3, np.inf)
        for i in range(N):
            xi, yi, i_acts = x[s, i], y[s, i], acts[s, i]
            for j in range(i + 1, N):
                dx = xi - x[s, j]
                dy = yi - y[s, j]
                d = np.sqrt(dx * dx + dy * dy)  # as StateBarriers.distance
                if d < low[DISTANCE]:  # NaN left out, as by np.fmin
                    low[DISTANCE] = d
                if d < fin[DISTANCE]:  # a distance is never -inf
                    fin[DISTANCE] = d
                if d < overlap:
                    close[s] += 1
                    ever_close[i, j] = True
                j_acts = acts[s, j]
                if i_acts and j_acts:
                    row, a, b = H2, i, j
                elif i_acts:
                    row, a, b = H4, i, j
                elif j_acts:
                    row, a, b = H4, j, i
                else:
                    continue
                if braking_family:
                    h = braking.crowd_pair(
                        s, a, b, ids, x, y, vx, vy, accel_limits, acts, dead, ds, kappa_low,
                        braking.BETA, grid,
                    )  # fmt: skip
                else:
                    h = d - d0
                if h < low[row]:
                    low[row] = h
                if h < fin[row] and h > -np.inf:
                    fin[row] = h
                if h < -VIOLATION_TOL:
                    below[row, s] = True
        lowest[:, s] = low
        finite[:, s] = fin
    return lowest, finite, below, close, ever_close


class StateBarriers:
    """Every barrier value of a chunk of C consecutive states, as the players define them.

    Robots that act are PLAYING or FINISHED; obstacles are ELIMINATED (static) or FAULT (moving,
    braked by the world). h1, h3: (C, N, 2) per axis of the robots that act (NaN for the
    others). distance: (C, N, N) centre distances (sqrt(dx^2 + dy^2), as the players compute
    d_ij), inf on the diagonal. h2: (C, N, N) the pair barrier between two robots that act (NaN
    elsewhere); h4: the same from a robot i that acts to an obstacle j. In the paper's family h1
    is eq:CBF1 and h2, h4 are d_ij - d0 (rlgl_player.barriers); in the braking family they are
    (B8), (B3) and (B9) (rlgl_player.braking). exits: (C, N) disks not wholly inside the walls.
    ids, speed_limits, accel_limits: (N,) the robots' ids, V_i and U_i in the states' order.
    """

    def __init__(
        self,
        scenario: Scenario,
        ids,
        speed_limits,
        accel_limits,
        positions,
        velocities,
        status,
        pairs: bool = True,
    ):
        """pairs=False: h1, h3, exits and out only, no distance, h2 and h4 (the summary takes those
        from ``pair_minima``)."""
        sc = scenario
        P, V = np.asarray(positions, float), np.asarray(velocities, float)
        status = np.asarray(status)
        self.out = (status == Status.ELIMINATED) | (status == Status.FAULT)
        acts = ~self.out
        n = P.shape[1]
        if sc.barrier == 'braking':
            x, y = np.ascontiguousarray(P[..., 0]), np.ascontiguousarray(P[..., 1])
            vx, vy = np.ascontiguousarray(V[..., 0]), np.ascontiguousarray(V[..., 1])
            accel = np.asarray(accel_limits, dtype=float)
            self.h1 = braking.crowd_walls(
                x, y, vx, vy, accel, acts, float(sc.width), float(sc.length), float(sc.radius),
                float(sc.kappa_low), braking.BETA,
            )  # fmt: skip
        else:
            h1 = playground_rows(
                P, V, sc.width, sc.length, sc.radius, sc.gamma_playground, sc.kappa_up
            )[0]
            self.h1 = np.where(acts[..., None], h1, np.nan)  # eq:CBF1
        V_max = np.broadcast_to(np.asarray(speed_limits, float)[None, :, None], V.shape)
        self.h3 = np.where(
            acts[..., None], velocity_rows(V, V_max, sc.gamma_velocity, sc.kappa_low)[0], np.nan
        )  # eq:CBF3
        r = sc.radius
        self.exits = (
            (P[..., 0] < r)
            | (P[..., 0] > sc.width - r)
            | (P[..., 1] < r)
            | (P[..., 1] > sc.length - r)
        )
        if not pairs:
            return
        dx = P[:, :, None, 0] - P[:, None, :, 0]
        dy = P[:, :, None, 1] - P[:, None, :, 1]
        # sqrt(dx * dx + dy * dy), in place: (C, N, N) arrays are large
        np.multiply(dx, dx, out=dx)
        dx += np.multiply(dy, dy, out=dy)
        self.distance = np.sqrt(dx, out=dx)
        self.distance[:, np.arange(n), np.arange(n)] = np.inf
        if sc.barrier == 'braking':
            h = braking.crowd_pairs(
                np.asarray(ids, dtype=np.int64),
                x,
                y,
                vx,
                vy,
                accel,
                acts,
                status == Status.ELIMINATED,
                float(sc.collision_distance),
                float(sc.kappa_low),
                braking.BETA,
                braking.DIRECTIONS,
            )
        else:
            h = self.distance - sc.d0
        self.h2 = np.where(acts[:, :, None] & acts[:, None, :], h, np.nan)
        self.h2[:, np.arange(n), np.arange(n)] = np.nan
        self.h4 = np.where(acts[:, :, None] & self.out[:, None, :], h, np.nan)

    def per_robot(self) -> np.ndarray:
        """(C, N, 6) in the order of H_FIELDS, as the players report them (h2/h4: row minima, inf
        if
        no such neighbour, NaN for an eliminated robot)."""

        def row_min(pair):
            out = np.where(np.isnan(pair), np.inf, pair).min(axis=2)
            out[self.out] = np.nan
            return out

        return np.stack(
            [
                self.h1[..., 0],
                self.h1[..., 1],
                row_min(self.h2),
                self.h3[..., 0],
                self.h3[..., 1],
                row_min(self.h4),
            ],
            axis=-1,
        )


def chunk_states(n_robots: int) -> int:
    """States per chunk: as many as CHUNK_ENTRIES pair entries allow."""
    return max(1, CHUNK_ENTRIES // max(1, n_robots * n_robots))


def _chunks(n_states: int, n_robots: int):
    size = chunk_states(n_robots)
    return [slice(a, min(a + size, n_states)) for a in range(0, n_states, size)]


def accel_limits_of(scenario: Scenario, ids) -> np.ndarray:
    """(N,) the accel limits U_i of robots ``ids`` (the scenario's draws, with its overrides)."""
    by_id = {r.robot_id: r.accel_limit for r in scenario.robots()}
    return np.array([by_id[int(rid)] for rid in ids], dtype=float)


def robot_barriers(traj: Trajectory) -> np.ndarray:
    """(S, N, 6) barrier values of every robot at every state, recomputed (H_FIELDS order)."""
    accel_limits = accel_limits_of(traj.scenario, traj.ids)
    return np.concatenate(
        [
            StateBarriers(
                traj.scenario,
                traj.ids,
                traj.speed_limits,
                accel_limits,
                traj.positions[c],
                traj.velocities[c],
                traj.status[c],
            ).per_robot()
            for c in _chunks(traj.n_states, len(traj.ids))
        ]
    )


class _Minimum:
    """The smallest value seen, at the first state that reached it, with every index there that
    holds it (ties: mirror-symmetric robots give exactly equal values)."""

    def __init__(self):
        self.value, self.step, self.t, self.where = None, None, None, []

    def add(self, per_state: np.ndarray, steps, t, where) -> None:
        """per_state (C,): the smallest finite value of each of C states (inf for none);
        where(s, value): the indices that hold value at state s."""
        value = float(per_state.min(initial=np.inf))
        if not np.isfinite(value) or (self.value is not None and value >= self.value):
            return
        s = int(np.flatnonzero(per_state == value)[0])
        self.value, self.step, self.t, self.where = (
            value,
            int(steps[s]),
            float(t[s]),
            where(s, value),
        )

    def add_values(self, values: np.ndarray, steps, t) -> None:
        """values (C, ...) of C states; NaN and +-inf count as no value."""
        per_state = _smallest_per_state(values)
        if np.isneginf(per_state).any():  # one pass over the chunk above, a second here
            per_state = _smallest_per_state(np.where(np.isfinite(values), values, np.inf))
        self.add(per_state, steps, t, lambda s, value: np.argwhere(values[s] == value))

    def robots(self, ids) -> dict:
        return {
            'value': self.value,
            't': self.t,
            'step': self.step,
            'robots': [int(ids[i]) for (i,) in self.where],
        }

    def pairs(self, ids, symmetric: bool) -> dict:
        pairs = {
            tuple(sorted((int(ids[i]), int(ids[j])))) if symmetric else (int(ids[i]), int(ids[j]))
            for i, j in self.where
        }
        return {
            'value': self.value,
            't': self.t,
            'step': self.step,
            'pairs': [list(p) for p in sorted(pairs)],
        }


def _both_axes(x: dict, y: dict) -> dict:
    """The smaller of the x and y minima, with the axis it is on."""
    if y['value'] is not None and (x['value'] is None or y['value'] < x['value']):
        return {**y, 'axis': 'y'}
    return {**x, 'axis': 'x' if x['value'] is not None else None}


class SummaryBuilder:
    """Accumulates the summary of a game from its states in order (see the module docstring)."""

    _BELOW = ('h1_x', 'h1_y', 'h2', 'h3_x', 'h3_y', 'h4')

    def __init__(self, scenario: Scenario, ids, speed_limits):
        self.scenario, self.ids = scenario, np.asarray(ids, dtype=int)
        self.speed_limits = np.asarray(speed_limits, float)
        self.accel_limits = accel_limits_of(scenario, self.ids)
        n = len(self.ids)
        self._robots = (scenario, self.ids, self.speed_limits, self.accel_limits)
        self._upper = np.triu(np.ones((n, n), dtype=bool), 1)
        self._min = {
            name: _Minimum() for name in ('h1_x', 'h1_y', 'h2', 'h3_x', 'h3_y', 'h4', 'distance')
        }
        self._below = dict.fromkeys(self._BELOW, 0)
        self._violations = self._overlaps = self._overlap_pair_steps = self._exits = 0
        self._overlap_pairs = set()
        self._first = {Status.ELIMINATED: {}, Status.FINISHED: {}}  # robot index -> (step, t)
        self._qp = dict.fromkeys(('solved', 'relaxed', 'infeasible', 'unanswered'), 0)
        self._last_qp = dict(
            self._qp
        )  # the latest state's share: not counted unless a state follows
        self._states = 0
        self._last = None  # (step, t, status) of the latest state
        self._verdicts = []
        # compiled (or loaded from numba's cache) now, not within a game
        still = np.zeros((1, n, 2))
        self._pair_minima(still, still, np.zeros((1, n), np.int8), np.ones((1, n), bool))

    def _pair_minima(self, positions, velocities, status, acts):
        """``pair_minima`` of a chunk of these robots' states; acts: (C, N) who plays."""
        sc = self.scenario
        return pair_minima(
            sc.barrier == 'braking',
            self.ids,
            np.ascontiguousarray(positions[..., 0]),
            np.ascontiguousarray(positions[..., 1]),
            np.ascontiguousarray(velocities[..., 0]),
            np.ascontiguousarray(velocities[..., 1]),
            self.accel_limits,
            acts,
            status == Status.ELIMINATED,
            float(sc.d0),
            float(sc.collision_distance),
            float(sc.radius),
            float(sc.kappa_low),
            braking.DIRECTIONS,
        )

    def add(self, steps, t, positions, velocities, status, qp_status=None) -> StateMinima:
        """A chunk of consecutive states (steps (C,), t (C,), positions (C, N, 2), ...) and the QP
        status of the commands that answered them ((C, N), -1 where none; None: no commands).
        Returns the chunk's per-state minima, computed on the way."""
        steps, t, status = np.asarray(steps), np.asarray(t, float), np.asarray(status)
        P, V = np.asarray(positions, float), np.asarray(velocities, float)
        b = StateBarriers(*self._robots, P, V, status, pairs=False)
        for name, values in (
            ('h1_x', b.h1[..., 0]),
            ('h1_y', b.h1[..., 1]),
            ('h3_x', b.h3[..., 0]),
            ('h3_y', b.h3[..., 1]),
        ):
            self._min[name].add_values(values, steps, t)
        lowest, finite, pairs_below, close, ever_close = self._pair_minima(P, V, status, ~b.out)
        for name, row in (('h2', H2), ('h4', H4), ('distance', DISTANCE)):
            where = functools.partial(self._pairs_at, name, P, V, status)
            self._min[name].add(finite[row], steps, t, where)
        below = {
            name: (values < -VIOLATION_TOL).reshape(len(steps), -1).any(axis=1)  # NaN: False
            for name, values in (
                ('h1_x', b.h1[..., 0]),
                ('h1_y', b.h1[..., 1]),
                ('h3_x', b.h3[..., 0]),
                ('h3_y', b.h3[..., 1]),
            )
        }
        below['h2'], below['h4'] = pairs_below[H2], pairs_below[H4]
        for name, hit in below.items():
            self._below[name] += int(hit.sum())
        self._violations += int(np.logical_or.reduce(list(below.values())).sum())
        self._overlaps += int((close > 0).sum())
        self._exits += int(b.exits.any(axis=1).sum())
        self._overlap_pair_steps += int(close.sum())
        self._overlap_pairs |= {
            (int(self.ids[i]), int(self.ids[j])) for i, j in np.argwhere(ever_close)
        }
        for kind, first in self._first.items():
            for s, i in np.argwhere(status == kind):
                first.setdefault(int(i), (int(steps[s]), float(t[s])))
        self._add_qp(status, qp_status)
        self._states += len(steps)
        self._last = (int(steps[-1]), float(t[-1]), status[-1].copy())
        h1, h3 = (_smallest_per_state(h) for h in (b.h1, b.h3))
        return StateMinima(h1, lowest[H2], h3, lowest[H4], lowest[DISTANCE])

    def _pairs_at(self, name, positions, velocities, status, s, value) -> np.ndarray:
        """The pairs (i, j) that hold value of h2, h4 or distance at state s of a chunk, found in
        StateBarriers' arrays of that one state (a new minimum: seldom after a game's start):
        i < j but for h4 (i acts, j does not)."""
        one = slice(s, s + 1)
        b = StateBarriers(*self._robots, positions[one], velocities[one], status[one])
        values = getattr(b, name)[0]
        if name != 'h4':
            values = np.where(self._upper, values, np.nan)
        return np.argwhere(values == value)

    def _add_qp(self, status, qp_status) -> None:
        """QP outcomes of integrated states: every state but the latest one, counted once the next
        one arrives (the final state is not answered; a cut-off recording's last state may not
        have been integrated)."""
        for name in self._qp:
            self._qp[name] += self._last_qp[name]
        q = np.full(status.shape, -1) if qp_status is None else np.asarray(qp_status)
        answer = (status != Status.ELIMINATED) & (status != Status.FAULT)
        counts = {
            'solved': (q == QPStatus.SOLVED),
            'relaxed': (q == QPStatus.RELAXED),
            'infeasible': (q == QPStatus.INFEASIBLE),
            'unanswered': answer & (q < 0),
        }
        for name, hit in counts.items():
            self._qp[name] += int(hit[:-1].sum())
            self._last_qp[name] = int(hit[-1].sum())

    def add_verdicts(self, verdicts) -> None:
        self._verdicts += list(verdicts)

    def summary(self, source: str = 'engine', complete: bool = True) -> dict:
        """The summary as one JSON-ready dict."""
        if self._last is None:
            raise ValueError(f'{source}: no state to summarize')
        sc, ids = self.scenario, self.ids
        m = self._min
        min_h = {
            'h1_x': m['h1_x'].robots(ids),
            'h1_y': m['h1_y'].robots(ids),
            'h2': m['h2'].pairs(ids, True),
            'h3_x': m['h3_x'].robots(ids),
            'h3_y': m['h3_y'].robots(ids),
            'h4': m['h4'].pairs(ids, False),
        }
        min_h['h1'] = _both_axes(min_h['h1_x'], min_h['h1_y'])
        min_h['h3'] = _both_axes(min_h['h3_x'], min_h['h3_y'])
        # by kind too: a robot can finish and be faulted at one step (a verdict's kind is the
        # number of the status it gives)
        reasons = {(v.robot_id, v.step, v.kind): v.reason for v in self._verdicts}

        def transitions(kind):
            out = [
                {'id': int(ids[i]), 't': t, 'step': step}
                for i, (step, t) in self._first[kind].items()
            ]
            for e in out:
                if (e['id'], e['step'], kind) in reasons:
                    e['reason'] = reasons[(e['id'], e['step'], kind)]
            return sorted(out, key=lambda e: (e['step'], e['id']))

        eliminated, finished = transitions(Status.ELIMINATED), transitions(Status.FINISHED)
        known = {(e['id'], e['step'], Status.ELIMINATED) for e in eliminated}
        known |= {(e['id'], e['step'], Status.FINISHED) for e in finished}
        missing = [
            v
            for v in self._verdicts
            if v.kind != VerdictKind.FAULT and (v.robot_id, v.step, v.kind) not in known
        ]
        notes = (
            [
                f'{len(missing)} verdict(s) without a matching status change in the states: '
                + ', '.join(f'robot {v.robot_id} step {v.step}' for v in missing)
            ]
            if missing
            else []
        )
        step, t, status = self._last
        return {
            'source': source,
            'complete': bool(complete),
            'robots': len(ids),
            'scenario': {
                'seed': int(sc.seed),
                'barrier': sc.barrier,
                'radius': sc.radius,
                'd0': sc.d0,
                'collision_distance': sc.collision_distance,
                'width': sc.width,
                'length': sc.length,
                'finish_y': sc.finish_y,
                'dt': sc.dt,
                'duration': sc.duration,
            },
            'sim_time': t,
            'states': self._states,
            'last_step': step,
            'eliminated': eliminated,
            'finished': finished,
            'faults': [
                {'id': v.robot_id, 't': v.t, 'step': v.step, 'reason': v.reason}
                for v in self._verdicts
                if v.kind == VerdictKind.FAULT
            ],
            'still_playing': [int(ids[i]) for i in np.flatnonzero(status == Status.PLAYING)],
            'min_h': {
                k: min_h[k] for k in ('h1', 'h1_x', 'h1_y', 'h2', 'h3', 'h3_x', 'h3_y', 'h4')
            },
            'violations': self._violations,
            'violations_by_h': dict(self._below),
            'violation_tol': VIOLATION_TOL,
            'overlaps': self._overlaps,
            'overlap_pair_steps': self._overlap_pair_steps,
            'overlap_pairs': [list(p) for p in sorted(self._overlap_pairs)],
            'min_distance': m['distance'].pairs(ids, True),
            'exits': self._exits,
            'qp': {**self._qp, 'states': self._states - 1},
            'notes': notes,
        }


def summarize(traj: Trajectory) -> dict:
    """The summary of a whole trajectory (engine game or recorded bag)."""
    builder = SummaryBuilder(traj.scenario, traj.ids, traj.speed_limits)
    for c in _chunks(traj.n_states, len(traj.ids)):
        builder.add(
            traj.steps[c],
            traj.t[c],
            traj.positions[c],
            traj.velocities[c],
            traj.status[c],
            traj.qp_status[c],
        )
    builder.add_verdicts(traj.verdicts)
    return builder.summary(source=traj.source, complete=traj.complete)


# ------------------------------------------------------------------------- text
def _fmt_min(entry: dict, pairs_word: str = 'pair') -> str:
    if entry['value'] is None:
        return 'none (no such robot or pair in the game)'
    if 'robots' in entry:
        who = ('robot ' if len(entry['robots']) == 1 else 'robots ') + ', '.join(
            map(str, entry['robots'])
        )
    else:
        who = ', '.join(f'{pairs_word} {a}-{b}' for a, b in entry['pairs'])
    axis = f' ({entry["axis"]})' if entry.get('axis') else ''
    return f'{entry["value"]: .6g}{axis}  {who} at t = {entry["t"]:.2f} s'


def format_summary(s: dict) -> str:
    sc = s['scenario']

    def who(entries):
        return ', '.join(f'{e["id"]} at {e["t"]:.2f} s' for e in entries) or 'none'

    lines = [
        f'game: {s["source"]}' + ('' if s['complete'] else ' (cut off or damaged)'),
        f'robots: {s["robots"]}, seed {sc["seed"]}; r0 {sc["radius"]:g} m, d0 {sc["d0"]:g} m, '
        f'playground {sc["width"]:g} x {sc["length"]:g} m, finish line y = {sc["finish_y"]:g} m, '
        f'dt {sc["dt"]:g} s, duration {sc["duration"]:g} s',
        f'sim time: {s["sim_time"]:.2f} s ({s["states"]} states, last step {s["last_step"]})',
        f'eliminated ({len(s["eliminated"])}): {who(s["eliminated"])}',
        f'finished ({len(s["finished"])}): {who(s["finished"])}',
        f'still playing at the end ({len(s["still_playing"])}): '
        f'{", ".join(map(str, s["still_playing"])) or "none"}',
    ]
    if s['faults']:
        lines.append(f'faults ({len(s["faults"])}): {who(s["faults"])}')
    if sc['barrier'] == 'braking':
        lines.append(
            f'barriers: braking family, collision distance Ds = {sc["collision_distance"]:g} m '
            f'(h1 walls (B8), h2 pairs H (B3), h3 velocity, h4 dead or faulted robots (B9); '
            f'docs/braking_barrier.md)'
        )
    lines.append('minimum barrier values over all recorded states (value, where):')
    m = s['min_h']
    for name in ('h1', 'h1_x', 'h1_y', 'h2', 'h3', 'h3_x', 'h3_y'):
        lines.append(f'  {name:5s}{_fmt_min(m[name])}')
    lines.append(f'  {"h4":5s}{_fmt_min(m["h4"], "robot-obstacle")}')
    by = ', '.join(f'{k} {v}' for k, v in s['violations_by_h'].items())
    lines.append(f'steps with any barrier < -{s["violation_tol"]:g}: {s["violations"]} ({by})')
    c = s['min_distance']
    closest = (
        f'{c["value"]:.4f} m ({", ".join(f"{a}-{b}" for a, b in c["pairs"])} at t = {c["t"]:.2f} '
        f's)'
        if c['value'] is not None
        else 'n/a'
    )
    allowed = (
        f'd0 = {sc["d0"]:g} m lets the certificate allow them when d0 < 2 r0'
        if sc['barrier'] == 'paper'
        else f'Ds = {sc["collision_distance"]:g} m > 2 r0: the certificate forbids them'
    )
    lines.append(
        f'disk overlaps (centre distance < 2 r0 = {2 * sc["radius"]:g} m, any two robots, dead '
        f'ones '
        f'included; {allowed}): '
        f'{s["overlaps"]} states, {s["overlap_pair_steps"]} pair-states, '
        f'{len(s["overlap_pairs"])} distinct pairs'
        + (
            f' ({", ".join(f"{a}-{b}" for a, b in s["overlap_pairs"][:12])}'
            f'{", ..." if len(s["overlap_pairs"]) > 12 else ""})'
            if s['overlap_pairs']
            else ''
        )
        + f'; closest {closest}'
    )
    lines.append(f'disks not wholly inside the walls: {s["exits"]} states')
    q = s['qp']
    lines.append(
        f'QP outcomes over the {q["states"]} integrated states: solved {q["solved"]}, '
        f'relaxed {q["relaxed"]}, infeasible {q["infeasible"]}; unanswered {q["unanswered"]}'
    )
    lines += [f'note: {n}' for n in s['notes']]
    return '\n'.join(lines)
