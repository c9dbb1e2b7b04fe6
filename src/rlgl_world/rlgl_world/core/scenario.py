"""The game's scenario: the paper's parameters as the default, robots drawn from a seed,
the start layout, YAML load/save with validation.

Defaults (paper, Section IV): 22 robots, r0 = 0.3, d0 = 0.4, L_x = 5, L_y = 35, G_y = 25,
V_i ~ U[1.5, 2], U_i ~ U[0.2, 0.5], eta_i ~ U[1, 1.5], kappa_low = 0.0141,
kappa_up = 0.2368, k_i = 1, all gammas 5, the paper's schedule.  Ours (the paper does not
give them):

- kappa_i ~ U[kappa_low, kappa_up] (the paper says only "unknown random").
- Draw order, from ``numpy.random.default_rng(seed)``: all N speed limits V, then all N
  accel limits U, then all N etas, then all N kappas (each one ``rng.uniform(lo, hi, N)``
  call).  Robot ids are 1..N; then per-robot ``overrides`` replace drawn values.
- dt = 0.01 s: the ECBF dynamics have time constant 1/gamma = 0.2 s, so gamma dt = 0.05
  (20 samples per time constant; the sampled-data violation of a continuous-time
  certificate is O(dt)); the tanh brake law's discrete stability needs
  U eps dt < 2 (here 0.5 * 100 * 0.01 = 0.5 < 1, no overshoot); every schedule time is a
  whole number of steps; a 22-player step costs well under 10 ms of computation.
- duration = 80 s (the paper's last snapshot), speed_tol = 0.01 m/s (see referee.py).
- brake_law = 'tanh' with eps = 100 (the paper's Remark against chattering).
- finished_policy = 'slot' (what a robot does past the finish line, which the paper leaves
  open; see ``rlgl_player.controller``): it runs out to a parking slot of
  ``rlgl_player.nominal.slot_grid`` with runout_margin = 0.3 m (slots keep h1 >= 0.3 at
  rest), slot_columns = 5 (0.935 m apart on L_x = 5), slot_row_pitch = 1.2 m (rows from
  y = 34.37 towards the line; 22 robots use 5 of the 7 rows that fit).  'brake' is the
  earlier rule (brake to rest right after the line), kept for comparison.
- What every player knows is ``rlgl_player.params.GameConstants``, validated there; the
  scenario extends it with what only the world knows, validated here.  Reading and writing
  YAML is ``scenario_file``.
- Start layout ``staggered`` (default): rows alternate between 6 and 5 robots, x spacing
  s = start_spacing = 0.8 m, the 6-rows at x = 0.5 .. 4.5 (margin m = 0.5) and the 5-rows
  half a spacing off, rows start_row_pitch = 0.7 m apart from y = 0.5; robot 1 at the back
  row's left, ids row by row.  22 robots -> rows of 6, 5, 6, 5 (y = 0.5, 1.2, 1.9, 2.6).
  Nearest neighbours are sqrt(0.4^2 + 0.7^2) = 0.806 m apart: >= 2 r0 = 0.6 (disks do not
  touch) and > d0 (h2 >= 0.406 at t = 0, not 0 as the 11-per-row layout would give);
  margin 0.5 > 1.1 r0 = 0.33 (h1 > 0).  With v = 0 at t = 0 every hdot is 0, so
  hdot + gamma h >= 0 too.  Why staggered and not a ``grid`` (also available): in a grid
  the robots of a column are exactly aligned in x, every pair row then acts along y only
  and the nominal x-input is -k v_x = 0, so a column stays one-dimensional and a robot
  sandwiched between a slower one ahead and a faster one behind has nowhere to go (a grid
  run of the paper's scenario collided, closest distance 0.002 m).
  ``start_positions`` may give the layout
  explicitly; it is validated the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rlgl_doll.schedule import TIME_TOL, Schedule
from rlgl_doll.values import shown
from rlgl_player.params import (
    GameConstants,
    PlayerParams,
    check_choice,
    check_number,
    constants_of,
)

__all__ = [
    'Scenario',
    'RobotSpec',
    'start_layout',
    'field_for',
    'START_LAYOUTS',
    'OVERRIDE_KEYS',
    'ROBOTS_PER_STRIP',
]

OVERRIDE_KEYS = ('speed_limit', 'accel_limit', 'eta', 'kappa')
START_LAYOUTS = ('staggered', 'grid')


#: The paper's field holds 22 robots on L_x = 5 m; a larger game gets another 5 m strip per 22.
ROBOTS_PER_STRIP = 22
_STRIP_WIDTH = 5.0
_STRIP_SLOT_COLUMNS = 5


def field_for(n_robots: int, width: float | None = None) -> dict:
    """The field of a game of n_robots, by one rule: ``k = ceil(N / 22)`` strips side by side,
    each the paper's (L_x = 5 m, 5 parking columns); so L_x = 5 k and slot_columns = 5 k, while
    L_y, G_y, the start rows and the slot rows stay the paper's. k = 1 up to 22 robots: the
    paper's layout exactly. The staggered start then fills 4 rows for any N (the paper's rows of 6
    and 5 become rows of about 6.3 k), every parking grid holds 35 k >= N robots, and the
    density at the start is the paper's. A scenario that sets width or slot_columns keeps them;
    the columns of a width it sets are those of the strips it holds, k at most (the paper's
    scenario written out, width 5, with 23 robots: 5 columns, not the 10 of a 10 m field).
    """
    strips = max(1, math.ceil(int(n_robots) / ROBOTS_PER_STRIP))
    if width is not None:
        strips = max(1, min(strips, math.floor(width / _STRIP_WIDTH)))
    return {'width': _STRIP_WIDTH * strips, 'slot_columns': _STRIP_SLOT_COLUMNS * strips}


@dataclass(frozen=True)
class RobotSpec:
    robot_id: int
    speed_limit: float
    accel_limit: float
    eta: float
    kappa: float
    start: tuple[float, float]


def start_layout(n, width, spacing, margin, kind='staggered', row_pitch=0.7):
    """Start positions (n, 2), robot 1 at the back row's left, ids row by row.

    ``grid``: rows of ``m = floor((width - 2 margin)/spacing) + 1`` robots, centred in x,
    rows ``spacing`` apart from ``y = margin``.  ``staggered``: rows alternate between m
    and m - 1 robots (each row centred, so odd rows sit half a spacing off), rows
    ``row_pitch`` apart; no robot starts straight behind its nearest neighbour.
    """
    fit = (width - 2.0 * margin) / spacing + 1e-9  # may be huge or inf: more than n never matters
    per_row = n + 1 if not fit < n else int(math.floor(fit)) + 1
    if per_row < 1 or (kind == 'staggered' and per_row < 2):
        raise ValueError(
            f'start_spacing = {spacing!r}: too few robots fit in a row of '
            f'width {width!r} with margin {margin!r}'
        )
    check_choice('start_layout', kind, START_LAYOUTS)
    pitch = spacing if kind == 'grid' else row_pitch
    out = []
    r = 0
    while len(out) < n:
        m = per_row if (kind == 'grid' or r % 2 == 0) else per_row - 1
        k = min(m, n - len(out))
        # a short last row keeps the row's lattice positions, centred
        for j in range(k):
            out.append((width / 2.0 + (j - (k - 1) / 2.0) * spacing, margin + r * pitch))
        r += 1
    return np.array(out, dtype=float).reshape(-1, 2)


@dataclass(frozen=True, kw_only=True)
class Scenario(GameConstants):
    """A whole game: the constants every player knows (GameConstants) and what only the world
    knows: the seed and the ranges robots are drawn from, per-robot overrides, the schedule, the
    duration, the referee's speed tolerance and the start layout. Frozen; validated once, here.
    Ranges are (low, high) tuples, start_positions a tuple of (x, y) or None, overrides
    {robot id: {key: value}} with keys from OVERRIDE_KEYS."""

    seed: int = 0
    speed_limit_range: tuple = (1.5, 2.0)
    accel_limit_range: tuple = (0.2, 0.5)
    eta_range: tuple = (1.0, 1.5)
    schedule: Schedule = field(default_factory=Schedule.paper)
    duration: float = 80.0
    speed_tol: float = 0.01
    start_layout: str = 'staggered'
    start_spacing: float = 0.8
    start_row_pitch: float = 0.7
    start_margin: float = 0.5
    start_positions: tuple | None = None
    overrides: dict = field(default_factory=dict)

    def _check_own(self) -> None:
        check_number('seed', self.seed, lo=0, integer=True)
        for name in ('duration', 'speed_tol', 'start_spacing', 'start_margin', 'start_row_pitch'):
            check_number(name, getattr(self, name), lo=0, lo_open=True)
        check_choice('start_layout', self.start_layout, START_LAYOUTS)
        self._check_ranges()
        self._check_times()
        self._check_overrides()
        self._check_start_positions()
        self.check_brake_stability(
            max(
                [self.accel_limit_range[1]]
                + [v['accel_limit'] for v in self.overrides.values() if 'accel_limit' in v]
            )
        )
        self._check_starts()

    def _check_ranges(self) -> None:
        for name, lowest in (
            ('speed_limit_range', 0.0),
            ('accel_limit_range', 0.0),
            ('eta_range', 1.0),
        ):
            rng = getattr(self, name)
            if not isinstance(rng, (list, tuple)) or len(rng) != 2:
                raise ValueError(f'{name} = {shown(rng)}: must be [low, high]')
            check_number(f'{name}[0]', rng[0], lo=lowest, lo_open=(lowest == 0.0))
            check_number(f'{name}[1]', rng[1])
            if rng[0] > rng[1]:
                raise ValueError(f'{name} = {list(rng)!r}: low > high')
            object.__setattr__(self, name, (float(rng[0]), float(rng[1])))

    def _check_times(self) -> None:
        """Every schedule time and the duration a whole number of control periods, within the
        TIME_TOL by which the schedule and the referee place a time on its step (a time further
        from it would fall on the step after, and the engine, which counts the steps, and the
        world, which compares times, would end a game apart); the duration at least one."""
        if not isinstance(self.schedule, Schedule):
            raise ValueError(f'schedule = {shown(self.schedule)}: must be a Schedule')
        for name, value in [('duration', self.duration)] + [
            ('schedule time', x) for x in self.schedule.finite_times()
        ]:
            steps = value / self.dt
            if not steps <= 2**53:  # beyond, a float step count is no longer exact (or is inf)
                raise ValueError(
                    f'{name} {value!r}: {steps:.3g} control periods of dt = {self.dt!r}, '
                    f'more than 2^53'
                )
            if abs(steps - round(steps)) > 1e-6 or abs(round(steps) * self.dt - value) > TIME_TOL:
                raise ValueError(
                    f'dt = {self.dt!r}: does not divide {name} {value!r} ({steps!r} steps)'
                )
        if round(self.duration / self.dt) < 1:
            raise ValueError(
                f'duration {self.duration!r}: shorter than one control period (dt = {self.dt!r})'
            )

    def _check_overrides(self) -> None:
        if not isinstance(self.overrides, dict):
            raise ValueError(
                f'overrides = {shown(self.overrides)}: must be a mapping id -> values'
            )
        for rid, values in self.overrides.items():
            if isinstance(rid, bool) or not isinstance(rid, int) or not 1 <= rid <= self.n_robots:
                raise ValueError(f'overrides: robot id {shown(rid)} not in 1..{self.n_robots}')
            if not isinstance(values, dict):
                raise ValueError(f'overrides[{rid}] = {shown(values)}: must be a mapping')
            for key, value in values.items():
                if key not in OVERRIDE_KEYS:
                    raise ValueError(
                        f'overrides[{rid}]: unknown key {shown(key)} (known: '
                        f'{", ".join(OVERRIDE_KEYS)})'
                    )
                if key == 'eta':
                    check_number(f'overrides[{rid}].eta', value, lo=1.0)
                elif key == 'kappa':
                    check_number(
                        f'overrides[{rid}].kappa', value, lo=self.kappa_low, hi=self.kappa_up
                    )
                else:
                    check_number(f'overrides[{rid}].{key}', value, lo=0, lo_open=True)
        object.__setattr__(
            self,
            'overrides',
            {
                rid: {k: float(v) for k, v in values.items()}
                for rid, values in self.overrides.items()
            },
        )

    def _check_start_positions(self) -> None:
        """start_positions, if given: n_robots pairs of finite numbers (then tuples of floats).
        Checked item by item before any array is made of it: the list may be anything."""
        given = self.start_positions
        if given is None:
            return
        if not isinstance(given, (list, tuple)):
            raise ValueError(f'start_positions = {shown(given)}: must be a list of [x, y]')
        if len(given) != self.n_robots:
            raise ValueError(
                f'start_positions: {len(given)} positions for n_robots = {self.n_robots}'
            )
        for i, p in enumerate(given):
            name = f'start position of robot {i + 1}'
            if not isinstance(p, (list, tuple)) or len(p) != 2:
                raise ValueError(f'{name} = {shown(p)}: must be [x, y]')
            check_number(f'{name}: x', p[0])
            check_number(f'{name}: y', p[1])
        object.__setattr__(self, 'start_positions', tuple((float(x), float(y)) for x, y in given))

    def _check_starts(self) -> None:
        """Every start inside the playground's 1.1 r0 margin, before the line, and no two robots
        closer than max(2 r0, collision distance) (d0 for the paper's barriers): no h <= 0 and no
        overlap at t = 0."""
        starts = self.starts()
        if starts.shape != (self.n_robots, 2):
            raise ValueError(
                f'start_positions: {len(starts)} positions for n_robots = {self.n_robots}'
            )
        margin = 1.1 * self.radius
        for i, (x, y) in enumerate(starts):
            if not (margin < x < self.width - margin and margin < y < self.length - margin):
                raise ValueError(
                    f'start position of robot {i + 1} = ({x:g}, {y:g}): outside '
                    f'the playground with the 1.1 r0 margin (h1 <= 0)'
                )
            if y >= self.finish_y:
                raise ValueError(
                    f'start position of robot {i + 1} = ({x:g}, {y:g}): already '
                    f'past the finish line G_y = {self.finish_y:g}'
                )
        if self.n_robots > 1:
            diff = starts[:, None, :] - starts[None, :, :]
            d = np.hypot(diff[..., 0], diff[..., 1]) + np.diag(np.full(self.n_robots, np.inf))
            i, j = np.unravel_index(np.argmin(d), d.shape)
            need = max(2 * self.radius, self.collision_distance)
            if d[i, j] < need:
                name = 'd0' if self.barrier == 'paper' else 'the collision distance'
                raise ValueError(
                    f'start positions of robots {i + 1} and {j + 1} are {d[i, j]:g} apart: '
                    f'overlapping or inside {name} (need >= max(2 r0, {name}) = {need:g})'
                )

    # ------------------------------------------------------------------ derived
    def starts(self) -> np.ndarray:
        """(N, 2) start positions: start_positions, or the start layout's."""
        if self.start_positions is None:
            return start_layout(
                self.n_robots,
                self.width,
                self.start_spacing,
                self.start_margin,
                self.start_layout,
                self.start_row_pitch,
            )
        return np.array(self.start_positions, dtype=float).reshape(-1, 2)  # checked: pairs

    def robots(self) -> list[RobotSpec]:
        """Draw V, U, eta, kappa (that order, N each) from default_rng(seed), apply overrides."""
        n = int(self.n_robots)
        rng = np.random.default_rng(int(self.seed))
        V = rng.uniform(*self.speed_limit_range, n)
        U = rng.uniform(*self.accel_limit_range, n)
        eta = rng.uniform(*self.eta_range, n)
        kappa = rng.uniform(self.kappa_low, self.kappa_up, n)
        starts = self.starts()
        out = []
        for i in range(n):
            o = self.overrides.get(i + 1, {})
            out.append(
                RobotSpec(
                    robot_id=i + 1,
                    speed_limit=float(o.get('speed_limit', V[i])),
                    accel_limit=float(o.get('accel_limit', U[i])),
                    eta=float(o.get('eta', eta[i])),
                    kappa=float(o.get('kappa', kappa[i])),
                    start=(float(starts[i, 0]), float(starts[i, 1])),
                )
            )
        return out

    def player_params(self) -> list[PlayerParams]:
        """PlayerParams for every robot (kappa_i stays with the world)."""
        game = constants_of(self)
        return [
            PlayerParams(
                **game,
                robot_id=r.robot_id,
                accel_limit=r.accel_limit,
                speed_limit=r.speed_limit,
                eta=r.eta,
            )
            for r in self.robots()
        ]

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt))
