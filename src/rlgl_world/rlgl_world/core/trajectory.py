"""A game state by state, as the in-process engine plays it and as a bag records it.

Index s of every array is the s-th state (world step ``steps[s]``, time ``t[s]``), the final
state included. Per-act arrays hold the command that answered state s, with NaN (floats) or -1
(codes) where no command did: eliminated robots, and every robot at the final state, which
nobody answers. Names are those of the Command message.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .referee import Verdict
from .scenario import Scenario

__all__ = ['H_FIELDS', 'Trajectory']

# : The barrier values a Command reports, in its field order (h2/h4: min over neighbours, inf if
# none).
H_FIELDS = ('h1_x', 'h1_y', 'h2_min', 'h3_x', 'h3_y', 'h4_min')


@dataclass
class Trajectory:
    """positions, velocities (S, N, 2); status (S, N); ids, speed_limits (N,) in the world's order.
    Per act: u, u_nominal (S, N, 2); mode, qp_status, light, phase, qp_iterations (S, N) int;
    solve_time, act_time (S, N) wall-clock seconds in the solver and in the whole act; h (S, N, 6)
    with columns H_FIELDS.
    verdicts: every Verdict in order. complete: False for a bag that was cut off or damaged,
    notes: then what its reader found (no metadata.yaml, where the file ends or is damaged).
    source: the bag's path, or 'engine'. lights: the doll's lights a bag recorded, as dicts
    (t, state, phase, phase_start, next_change). wall_time: seconds the engine's steps took, set-up
    excluded (None for a bag)."""

    scenario: Scenario
    ids: np.ndarray
    speed_limits: np.ndarray
    steps: np.ndarray
    t: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    status: np.ndarray
    u: np.ndarray
    u_nominal: np.ndarray
    mode: np.ndarray
    qp_status: np.ndarray
    qp_iterations: np.ndarray
    solve_time: np.ndarray
    act_time: np.ndarray
    light: np.ndarray
    phase: np.ndarray
    h: np.ndarray
    verdicts: list = field(default_factory=list)
    complete: bool = True
    notes: list = field(default_factory=list)
    source: str = 'engine'
    lights: list = field(default_factory=list)
    wall_time: float | None = None

    @classmethod
    def empty(cls, scenario: Scenario, ids, speed_limits, n_states: int, **kwargs) -> Trajectory:
        """n_states states of len(ids) robots, every entry still unknown (NaN, -1)."""
        S, N = int(n_states), len(ids)

        def codes(dtype=np.int8):
            return np.full((S, N), -1, dtype=dtype)

        return cls(
            scenario=scenario,
            ids=np.asarray(ids, dtype=int),
            speed_limits=np.asarray(speed_limits, float),
            steps=np.arange(S, dtype=np.int64),
            t=np.full(S, np.nan),
            positions=np.full((S, N, 2), np.nan),
            velocities=np.full((S, N, 2), np.nan),
            status=codes(),
            u=np.full((S, N, 2), np.nan),
            u_nominal=np.full((S, N, 2), np.nan),
            mode=codes(),
            qp_status=codes(),
            qp_iterations=codes(np.int32),
            solve_time=np.full((S, N), np.nan),
            act_time=np.full((S, N), np.nan),
            light=codes(),
            phase=codes(np.int32),
            h=np.full((S, N, len(H_FIELDS)), np.nan),
            **kwargs,
        )

    def cut(self, n_states: int) -> Trajectory:
        """The first n_states states (an engine game that ended before its duration)."""
        arrays = {
            name: getattr(self, name)[:n_states]
            for name in (
                'steps',
                't',
                'positions',
                'velocities',
                'status',
                'u',
                'u_nominal',
                'mode',
                'qp_status',
                'qp_iterations',
                'solve_time',
                'act_time',
                'light',
                'phase',
                'h',
            )
        }
        return Trajectory(
            scenario=self.scenario,
            ids=self.ids,
            speed_limits=self.speed_limits,
            verdicts=self.verdicts,
            complete=self.complete,
            source=self.source,
            lights=self.lights,
            wall_time=self.wall_time,
            **arrays,
        )

    @property
    def n_states(self) -> int:
        return len(self.steps)

    @property
    def n_steps(self) -> int:
        """Steps integrated: every state but the final one."""
        return len(self.steps) - 1

    def verdicts_of(self, kind) -> list[Verdict]:
        return [v for v in self.verdicts if v.kind == kind]
