"""In-process game engine: the World (true dynamics + referee) and ``run_game``, which wires
one ``rlgl_player.controller.Player`` per robot to the World with no ROS.

It is the reference the ROS node graph is checked against (same inputs in the same order
give bit-identical arrays) and the engine for offline experiments.

One step k (t_k = k dt):
1. every robot that is not ELIMINATED acts on the state at t_k: its own position and
   velocity, ``finished`` = status FINISHED, and all other robots as ``Neighbours``
   (PLAYING and FINISHED ones as pair neighbours, ELIMINATED ones as obstacles, with the
   ``finished`` mask = status FINISHED, from which each player derives its parking slot
   under finished_policy 'slot'), in id order;
2. ``World.step(u)`` integrates every non-eliminated robot over [t_k, t_k + dt] with its
   true kappa (exact ZOH, ``dynamics.step_live``), sets t_{k+1}, runs the referee on the
   new state, freezes newly eliminated robots (v = 0).
Fault policy: a robot whose player failed (missed the deadline, sent a bad command, its process
ended) gets status FAULT with one FAULT verdict naming the cause, and maximum braking
``u = -U_i sign(v_i)`` at that step and every step after; the other players keep clear of it as
of a moving obstacle that does not cooperate (``rlgl_player.barriers.pair_row``).

"""

from __future__ import annotations

import time

import numpy as np

from rlgl_doll.schedule import LightState
from rlgl_player.controller import Crowd, Player

from .dynamics import step_live, zoh_coefficients
from .referee import Referee, Status, Verdict, VerdictKind
from .scenario import Scenario
from .trajectory import Trajectory

__all__ = ['World', 'run_game']


class World:
    """Owns the scenario, the true kappas and the state arrays."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        robots = scenario.robots()
        self.ids = np.array([r.robot_id for r in robots], dtype=int)
        self.kappa = np.array([r.kappa for r in robots])
        self.accel_limits = np.array([r.accel_limit for r in robots])
        self.referee = Referee(
            scenario.schedule, scenario.finish_y, scenario.speed_tol, scenario.duration
        )
        self.dt = float(scenario.dt)
        self._zoh = zoh_coefficients(self.kappa, self.dt)  # kappa and dt never change
        self.step_index = 0
        self.t = 0.0
        self.positions = np.array([r.start for r in robots], dtype=float).reshape(-1, 2)
        self.velocities = np.zeros_like(self.positions)
        self.status = np.full(len(robots), Status.PLAYING, dtype=np.int8)
        self._index = {int(rid): i for i, rid in enumerate(self.ids)}
        # compiled (or loaded from numba's cache) now, not within the first step's deadline
        step_live(self.positions, self.velocities, self.velocities, self.accel_limits,
                  self.status != Status.ELIMINATED, *self._zoh)  # fmt: skip
        self.referee.judge(0, 0.0, self.ids, self.positions, self.velocities, self.status.copy())

    @property
    def n(self) -> int:
        return len(self.ids)

    def fault_input(self, i: int) -> np.ndarray:
        """Fault policy: maximum braking ``-U_i sign(v_i)``."""
        return -self.accel_limits[i] * np.sign(self.velocities[i])

    def step(self, u, faulted=None) -> list[Verdict]:
        """Integrate one control period with inputs u (N, 2) and judge the new state.

        faulted: {robot id: reason} of robots whose player failed at this step (missed its
        deadline, sent a bad command, or its process ended). Each gets one FAULT verdict with
        that reason and status FAULT, and from then on the fault policy every step (its u is
        ignored), since a player that failed cannot be trusted to be back in time.
        """
        u = np.array(u, dtype=float).reshape(self.n, 2)
        verdicts: list[Verdict] = []
        for rid, reason in sorted((faulted or {}).items()):
            i = self._index[rid]
            if self.status[i] in (Status.ELIMINATED, Status.FAULT):
                continue
            self.status[i] = Status.FAULT
            verdicts.append(
                Verdict(
                    int(rid),
                    VerdictKind.FAULT,
                    self.t,
                    self.step_index,
                    float(np.linalg.norm(self.velocities[i])),
                    f'{reason}: maximum braking from now on',
                )
            )
        for i in np.flatnonzero(self.status == Status.FAULT):
            u[i] = self.fault_input(i)
        self.positions, self.velocities = step_live(
            self.positions,
            self.velocities,
            u,
            self.accel_limits,
            self.status != Status.ELIMINATED,
            *self._zoh,
        )
        self.step_index += 1
        self.t = self.step_index * self.dt
        judged = self.referee.judge(
            self.step_index, self.t, self.ids, self.positions, self.velocities, self.status
        )
        for v in judged:  # step_live has already stopped the robots eliminated before
            if v.kind == VerdictKind.ELIMINATED:
                self.velocities[self._index[v.robot_id]] = 0.0
        return verdicts + judged

    def game_over(self) -> bool:
        return self.referee.game_over(self.t, self.velocities, self.status)


def run_game(
    scenario: Scenario,
    qp_settings: dict | None = None,
    max_steps: int | None = None,
    on_act=None,
    faults: dict | None = None,
) -> Trajectory:
    """Play a whole game in-process (no ROS); its Trajectory, with the wall time its steps took
    (``wall_time``: from the first step to the end, its set-up excluded, as the node graph's
    ``GameReport.wall`` excludes making and connecting its nodes).

    on_act(step, robot_id, ControlResult), if given, sees every act as it happens: all that a
    player's Command reports. faults {step: {robot id: reason}}: players that fail at that step
    (as a silent player does in the node graph), handed to ``World.step``.
    """
    world = World(scenario)
    players = [
        Player(pp, scenario.schedule, qp_settings=qp_settings) for pp in scenario.player_params()
    ]
    N = world.n
    S = scenario.n_steps if max_steps is None else min(scenario.n_steps, int(max_steps))
    ids = world.ids
    traj = Trajectory.empty(scenario, ids, [r.speed_limit for r in scenario.robots()], S + 1)
    u = np.zeros((N, 2))
    s = 0
    wall0 = time.perf_counter()
    while True:
        P, V, st = world.positions, world.velocities, world.status
        traj.t[s], traj.positions[s], traj.velocities[s], traj.status[s] = world.t, P, V, st
        if s == S or world.game_over():
            break
        t = world.t
        crowd = Crowd(
            ids,
            P[:, 0].copy(),
            P[:, 1].copy(),
            V[:, 0].copy(),
            V[:, 1].copy(),
            world.accel_limits,
            st == Status.ELIMINATED,
            st == Status.FINISHED,
            st == Status.FAULT,
        )
        acting = np.flatnonzero((st != Status.ELIMINATED) & (st != Status.FAULT))
        results, act_times = [], []
        for i in acting.tolist():
            start = time.perf_counter()
            r = players[i].act(t, crowd, i)
            act_times.append(time.perf_counter() - start)
            if on_act is not None:
                on_act(s, int(ids[i]), r)
            results.append(r)
        # one assignment per array for the whole step: per-robot item writes cost the engine
        # about 3 ms a step at 456 robots
        u[:] = 0.0
        if results:
            u[acting] = [r.u for r in results]
            traj.act_time[s, acting] = act_times
            traj.u_nominal[s, acting] = [r.u_nominal for r in results]
            traj.mode[s, acting] = [r.mode for r in results]
            traj.qp_status[s, acting] = [r.qp.status for r in results]
            traj.qp_iterations[s, acting] = [r.qp.iterations for r in results]
            traj.solve_time[s, acting] = [r.qp.solve_time for r in results]
            traj.light[s, acting] = [
                LightState.GREEN if r.green else LightState.RED for r in results
            ]
            traj.phase[s, acting] = [r.phase_k for r in results]
            traj.h[s, acting] = [
                (r.h1[0], r.h1[1], r.h2_min, r.h3[0], r.h3[1], r.h4_min) for r in results
            ]
        traj.u[s] = np.where((st != Status.ELIMINATED)[:, None], u, np.nan)
        traj.verdicts += world.step(u, (faults or {}).get(s))
        s += 1
    traj = traj.cut(s + 1)
    traj.wall_time = time.perf_counter() - wall0
    return traj
