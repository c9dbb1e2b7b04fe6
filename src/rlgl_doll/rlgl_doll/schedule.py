"""The doll's schedule: when it shouts "green light" and "red light".

Assumption 3 of the paper (label ``as:red-green-time``): green at ``t_g_k``, red at
``t_r_k`` for ``k = 1..K``, with ``t_g_1 = 0`` and ``t_r_K = +inf``; every robot knows
the schedule.  Phase ``k`` is the half-open interval ``[t_g_k, t_g_{k+1})`` (the last one
never ends); inside it the light is green on ``[t_g_k, t_r_k)`` and red on
``[t_r_k, t_g_{k+1})``.

Time tolerance at boundaries
----------------------------
The world uses ``t = step * dt`` exactly, and ``step * dt`` may land a few ulps off a
schedule time (``29 * 0.1 == 2.9000000000000004``, ``3 * 0.1 == 0.30000000000000004``,
and with other products a few ulps below).  ``phase_at`` therefore treats ``t`` as
being at or after a boundary ``b`` when ``t >= b - TIME_TOL`` with
``TIME_TOL = 1e-9`` s: far below any control period in use (>= 1e-4 s) and far above the
rounding error of ``step * dt`` for any game shorter than ~1e6 s.  So a sample at
``t = 7 - 1e-15`` is already red, as it should be.

Pure Python, no ROS.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Any

from .values import shown

__all__ = ['Schedule', 'Phase', 'LightState', 'TIME_TOL']

#: Tolerance (s) under which a time is considered to have reached a schedule boundary.
TIME_TOL = 1e-9


class LightState(IntEnum):
    """The doll's light, as Light.state (and Command.light) carry it."""

    GREEN = 1
    RED = 2


@dataclass(frozen=True)
class Phase:
    """Where a time ``t`` falls in the schedule.

    k: 1-based phase index (phase k is ``[t_g_k, t_g_{k+1})``).
    green: True on ``[t_g_k, t_r_k)``, False on ``[t_r_k, t_g_{k+1})``.
    start: time the current light started (``t_g_k`` if green else ``t_r_k``).
    next_change: time the light changes next (``t_r_k`` if green, ``t_g_{k+1}`` if red;
        ``inf`` during the last green).
    """

    k: int
    green: bool
    start: float
    next_change: float

    @property
    def light(self) -> LightState:
        return LightState.GREEN if self.green else LightState.RED


@dataclass(frozen=True)
class Schedule:
    """Green/red light times (Assumption ``as:red-green-time``).

    ``green[k-1] = t_g_k``, ``red[k-1] = t_r_k``; ``green[0] == 0``; the last red is
    ``math.inf``; ``t_g_k < t_r_k < t_g_{k+1}``.
    """

    green: tuple[float, ...]
    red: tuple[float, ...]

    def __post_init__(self) -> None:
        g = tuple(float(x) for x in self.green)
        r = tuple(float(x) for x in self.red)
        object.__setattr__(self, 'green', g)
        object.__setattr__(self, 'red', r)
        if len(g) == 0:
            raise ValueError('schedule.green: must hold at least one time (t_g_1 = 0)')
        if len(g) != len(r):
            raise ValueError(
                f'schedule: green has {len(g)} times but red has {len(r)}; they must pair up'
            )
        for name, seq in (('green', g), ('red', r)):
            for k, x in enumerate(seq, start=1):
                if math.isnan(x):
                    raise ValueError(f'schedule.{name}[{k}] = {x!r} is not a number')
        if g[0] != 0.0:
            raise ValueError(f'schedule.green[1] = {g[0]!r}: t_g_1 must be 0')
        if not math.isinf(r[-1]) or r[-1] < 0:
            raise ValueError(f'schedule.red[{len(r)}] = {r[-1]!r}: the last red must be inf')
        for k in range(len(g)):
            if math.isinf(g[k]):
                raise ValueError(f'schedule.green[{k + 1}] = {g[k]!r} must be finite')
            if not g[k] < r[k]:
                raise ValueError(
                    f'schedule.red[{k + 1}] = {r[k]!r} must be later than green[{k + 1}] = '
                    f'{g[k]!r}'
                )
            if k + 1 < len(g):
                if math.isinf(r[k]):
                    raise ValueError(
                        f'schedule.red[{k + 1}] = {r[k]!r}: only the last red may be inf'
                    )
                if not r[k] < g[k + 1]:
                    raise ValueError(
                        f'schedule.green[{k + 2}] = {g[k + 1]!r} must be later than '
                        f'red[{k + 1}] = {r[k]!r}'
                    )
        # Every light of the schedule in order, and its Phase, made once: phase_at is asked by
        # every player each step, and a frozen dataclass costs microseconds to make.
        bounds, phases = [], []
        for k in range(len(g)):
            nxt = g[k + 1] if k + 1 < len(g) else math.inf
            bounds += [g[k], r[k]]
            phases += [Phase(k + 1, True, g[k], r[k]), Phase(k + 1, False, r[k], nxt)]
        object.__setattr__(self, '_bounds', tuple(bounds))
        object.__setattr__(self, '_phases', tuple(phases))

    # ------------------------------------------------------------------ constructors
    @classmethod
    def paper(cls) -> Schedule:
        """The paper's Section IV schedule: ``t_g_k = 8(k-1)``, ``t_r_k = 8k-1`` for
        ``k = 1..8``, ``t_g_9 = 64``, ``t_r_9 = inf``."""
        green = tuple(8.0 * (k - 1) for k in range(1, 10))
        red = tuple(8.0 * k - 1.0 for k in range(1, 9)) + (math.inf,)
        return cls(green=green, red=red)

    # ------------------------------------------------------------------ queries
    @property
    def n_phases(self) -> int:
        return len(self.green)

    def phase_index(self, t: float) -> int:
        """1-based k with ``t_g_k <= t (+TIME_TOL) < t_g_{k+1}``; times before 0 are
        phase 1."""
        k = bisect.bisect_right(self.green, t + TIME_TOL)
        return max(k, 1)

    def phase_at(self, t: float) -> Phase:
        """Phase containing ``t`` (boundaries reached within ``TIME_TOL``; times before 0 are
        in the first green)."""
        return self._phases[max(bisect.bisect_right(self._bounds, t + TIME_TOL) - 1, 0)]

    def is_green(self, t: float) -> bool:
        return self.phase_at(t).green

    def current_red(self, t: float) -> float:
        """``t_r_k`` of the phase k containing ``t`` (used by the stop rule eq:stop-time)."""
        return self.red[self.phase_index(t) - 1]

    def next_green(self, t: float) -> float:
        """``t_g_{k+1}`` of the phase containing ``t`` (``inf`` in the last phase)."""
        k = self.phase_index(t)
        return self.green[k] if k < len(self.green) else math.inf

    def finite_times(self) -> tuple[float, ...]:
        """All finite schedule times, sorted (used to check that dt divides them)."""
        return tuple(sorted(x for x in self.green + self.red if math.isfinite(x)))

    # ------------------------------------------------------------------ YAML helpers
    def to_dict(self) -> dict[str, Any]:
        """Plain dict; the infinite last red is written as the string ``"inf"``."""
        return {
            'green': [float(x) for x in self.green],
            'red': [('inf' if math.isinf(x) else float(x)) for x in self.red],
        }

    @classmethod
    def from_dict(cls, d: Any) -> Schedule:
        if isinstance(d, str) and d == 'paper':
            return cls.paper()
        if not isinstance(d, dict):
            raise ValueError(
                f"schedule = {shown(d)}: expected 'paper' or a mapping with green/red"
            )
        unknown = set(d) - {'green', 'red'}
        if unknown:
            raise ValueError(f'schedule: unknown key(s) {sorted(map(shown, unknown))}')
        if 'green' not in d or 'red' not in d:
            raise ValueError(f"schedule = {shown(d)}: needs both 'green' and 'red'")

        def conv(name: str, seq: Any) -> tuple[float, ...]:
            if not isinstance(seq, (list, tuple)):
                raise ValueError(f'schedule.{name} = {shown(seq)}: expected a list of times')
            out = []
            for k, x in enumerate(seq, start=1):
                if isinstance(x, str) and x.strip().lower() in ('inf', '.inf', '+inf'):
                    out.append(math.inf)
                elif isinstance(x, (int, float)) and not isinstance(x, bool):
                    try:
                        out.append(float(x))
                    except OverflowError:  # an integer beyond the float range
                        raise ValueError(f'schedule.{name}[{k}] = {shown(x)}: too large') from None
                else:
                    raise ValueError(f'schedule.{name}[{k}] = {shown(x)} is not a time')
            return tuple(out)

        return cls(green=conv('green', d['green']), red=conv('red', d['red']))
