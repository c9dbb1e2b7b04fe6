"""The referee: who moved in the red light, who crossed the finish line, when the game ends.

Numbers shared with the ROS messages:
status PLAYING = 0, ELIMINATED = 1, FINISHED = 2, FAULT = 3; verdict kinds ELIMINATED = 1,
FINISHED = 2, FAULT = 3.

Rules (the paper leaves them open; these are ours):
- Movement: a robot is MOVING at a sample time ``t_k = step * dt`` when its speed
  ``|v| = sqrt(v_x^2 + v_y^2)`` exceeds ``speed_tol`` (default 0.01 m/s).  The
  tolerance must exceed the residual chatter a rule-abiding robot at rest can show: with
  the ``sign`` brake law the velocity chatters with amplitude ``U_i dt <= 0.5 * 0.01 =
  0.005 m/s``; 0.01 m/s is twice that and still 150x below the slowest top speed.
- It is looked at on every sample with ``t_k in [t_r_k, t_g_{k+1})`` (``Schedule.phase_at``
  red, boundary tolerance 1e-9 s): the first look is AT ``t_r_k``, the last one the sample
  before ``t_g_{k+1}``.
- Finish: ``p_y >= G_y`` at a sample.
- Order when both happen at the same sample: elimination first.  A robot still PLAYING
  that is moving at a red sample is eliminated even if the same sample also finds it past
  the line; one FINISHED at an earlier sample is never checked for movement again.
- ELIMINATED robots are frozen by the world (``v = 0``, position kept) and become static
  obstacles for the others; FINISHED robots keep being simulated and stay neighbours of
  everyone: what they do is the players' ``finished_policy`` (default 'slot': run out to
  a parking slot beyond the line and stop there; 'brake': brake to rest right after the
  line; see ``rlgl_player.controller``).
- End of game: at ``t >= duration`` (default 80 s, the paper's last snapshot), or earlier
  once no robot is PLAYING and every FINISHED robot is at rest (``|v| <= speed_tol``).
Pure numpy and numba, no ROS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
from numba import njit

from rlgl_doll.schedule import TIME_TOL, Schedule

__all__ = ['Status', 'VerdictKind', 'Verdict', 'Referee']


class Status:
    """A robot's status, as WorldState.status carries it. Plain ints, not an IntEnum: the world
    compares whole status arrays with them about ten times a step, and numpy compares an array
    with an IntEnum member 5 times slower than with an int (3 against 0.6 us at N = 22)."""

    PLAYING = 0
    ELIMINATED = 1
    FINISHED = 2
    FAULT = 3  # its player failed: braked fully by the world, judged no more
    ALL = (PLAYING, ELIMINATED, FINISHED, FAULT)


class VerdictKind(IntEnum):
    """What a Verdict says, as Verdict.kind carries it."""

    ELIMINATED = 1
    FINISHED = 2
    FAULT = 3


@dataclass(frozen=True)
class Verdict:
    robot_id: int
    kind: int
    t: float
    step: int
    speed: float
    reason: str


class Referee:
    def __init__(self, schedule: Schedule, finish_y: float, speed_tol: float, duration: float):
        if not speed_tol > 0:
            raise ValueError(f'speed_tol = {speed_tol!r}: must be > 0')
        self.schedule = schedule
        self.finish_y = float(finish_y)
        self.speed_tol = float(speed_tol)
        self.duration = float(duration)

    def judge(self, step: int, t: float, ids, positions, velocities, status) -> list[Verdict]:
        """Apply the rules at sample ``t``; updates ``status`` (N,) IN PLACE and returns the
        verdicts, eliminations first, each group in robot order.  Freezing is the world's
        job."""
        n = len(status)
        speeds, kinds = np.empty(n), np.empty(n, np.int8)
        phase = self.schedule.phase_at(t)
        if not judged_in_place(
            status, positions, velocities, not phase.green, self.speed_tol, self.finish_y,
            speeds, kinds,
        ):  # fmt: skip
            return []
        verdicts = [
            Verdict(
                int(ids[i]),
                VerdictKind.ELIMINATED,
                float(t),
                int(step),
                float(speeds[i]),
                f'moving at {speeds[i]:.4f} m/s > {self.speed_tol} m/s during red light '
                f'(phase {phase.k}, red since {phase.start:g} s)',
            )
            for i in np.flatnonzero(kinds == _ELIMINATED)
        ]
        verdicts += [
            Verdict(
                int(ids[i]),
                VerdictKind.FINISHED,
                float(t),
                int(step),
                float(speeds[i]),
                f'p_y = {positions[i, 1]:.4f} >= G_y = {self.finish_y:g}',
            )
            for i in np.flatnonzero(kinds == _FINISHED)
        ]
        return verdicts

    def game_over(self, t: float, velocities, status) -> bool:
        """True at ``t >= duration`` or once nobody is PLAYING and every FINISHED (or FAULT)
        robot is at rest."""
        if t >= self.duration - TIME_TOL:
            return True
        if (status == Status.PLAYING).any():  # the method: np.any costs 2 us more
            return False
        fin = (status == Status.FINISHED) | (status == Status.FAULT)
        if not fin.any():
            return True
        v = velocities[fin]
        return bool(np.all(np.sqrt(np.einsum('ij,ij->i', v, v)) <= self.speed_tol))


# plain ints for the kernel (numba reads module globals as constants); a verdict's kind is the
# number of the status it gives
_PLAYING, _ELIMINATED, _FINISHED = Status.PLAYING, Status.ELIMINATED, Status.FINISHED


@njit(cache=True)
def judged_in_place(status, positions, velocities, red, speed_tol, finish_y, speeds, kinds):
    """The rules of Referee.judge for N robots, compiled (in numpy they were a dozen small array
    operations a step): a robot PLAYING is eliminated if red and its speed |v| exceeds speed_tol,
    else finished if p_y >= finish_y. Writes speeds (N,) and kinds (N,), the VerdictKind each
    robot gets (0: none), updates status; returns the number of verdicts."""
    count = 0
    for i in range(len(status)):
        vx, vy = velocities[i, 0], velocities[i, 1]
        speeds[i] = speed = math.sqrt(vx * vx + vy * vy)
        kind = 0
        if status[i] == _PLAYING:
            if red and speed > speed_tol:
                kind = _ELIMINATED
            elif positions[i, 1] >= finish_y:
                kind = _FINISHED
        if kind:
            status[i] = kind
            count += 1
        kinds[i] = kind
    return count
