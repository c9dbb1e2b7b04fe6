"""A recorded game read back from its bag as a Trajectory (no rclpy, nothing built needed).

The bag carries its own message definitions, and a bag whose recorder was killed (or whose
file was cut or damaged) is read up to its last readable message: ``complete`` is then False
and ``notes`` says what was wrong. The bag holds every command sent; the Trajectory has those the
world took (``accepted_commands``), as the game's own summary counts them.
"""

from __future__ import annotations

from array import array
from pathlib import Path

import numpy as np

from rlgl_doll import topics
from rlgl_world.core.referee import Verdict, VerdictKind
from rlgl_world.core.scenario_file import scenario_from_text
from rlgl_world.core.trajectory import H_FIELDS, Trajectory
from rlgl_world.offline.bag_types import BadBag, iter_raw_messages, typestore_from_bag

__all__ = ['BadBag', 'accepted_commands', 'load', 'light_at']

#: The note of a bag directory without metadata.yaml: its recorder never closed it.
NO_METADATA = 'no metadata.yaml: the recording was cut off (recorder killed, or its disk full?)'


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def load(bag: Path | str) -> Trajectory:
    """The game recorded in `bag` (a bag directory or its .mcap file); BadBag naming the path for
    anything that is not a readable rlgl game recording."""
    path = Path(bag)
    try:
        return _load(path)
    except BadBag:
        raise
    except ValueError as exc:
        detail = ' '.join(str(exc).split())
        raise BadBag(detail if str(path) in detail else f'{path}: {detail}') from None
    except Exception as exc:  # mcap / CDR errors: a damaged or foreign file
        detail = ' '.join(str(exc).split())  # one line, whatever the library said
        raise BadBag(
            f'{path}: cannot read it as an rlgl bag ({type(exc).__name__}: {detail[:200]})'
        ) from None


def _load(bag: Path) -> Trajectory:
    store = typestore_from_bag(bag)
    found = _Messages()
    ends, damaged = [], None
    for n, raw in enumerate(iter_raw_messages(bag, ends), start=1):
        try:
            found.take(store, raw)
        except Exception as exc:  # a damaged payload (or a type whose definition is damaged)
            damaged = f'message {n} (on {raw.topic}) cannot be decoded ({type(exc).__name__}): '
            damaged += 'damaged, read up to it'
            break
    notes = [f'{end.path.name} {end.problem}' for end in ends if end.problem]
    notes += [damaged] if damaged else []
    if bag.is_dir() and not (bag / 'metadata.yaml').exists():
        notes.insert(0, NO_METADATA)
    states, verdicts, lights = found.states, found.verdicts, found.lights
    commands, robots, order = found.command_columns()
    scenario_yaml = found.scenario_yaml
    if not states:
        raise BadBag(
            f'{bag}: no {topics.STATE.name} message: not an rlgl game recording'
            + (f' ({"; ".join(notes)})' if notes else '')
        )
    if scenario_yaml is None:
        raise BadBag(
            f'{bag}: no {topics.SCENARIO.name} message: r0, d0 and the playground are unknown'
        )
    states.sort(key=lambda m: m.step)
    ids = np.array(states[0].id, dtype=int)
    games = sorted({m.game_id for m in states})
    steps = [m.step for m in states]
    if (
        len(games) > 1
        or len(set(steps)) != len(steps)
        or any(list(m.id) != list(ids) for m in states)
    ):
        raise BadBag(
            f'{bag}: world states of more than one game (game ids {games}): '
            f'was another game running on the same ROS_DOMAIN_ID?'
        )
    columns = ('x', 'y', 'vx', 'vy', 'status')
    if any(len(getattr(m, name)) != len(ids) for m in states for name in columns):
        raise BadBag(f'{bag}: a /world/state message whose arrays differ in length')
    traj = Trajectory.empty(
        scenario_from_text(scenario_yaml),
        ids,
        states[0].speed_limit,
        len(states),
        source=str(bag),
        complete=not notes,
        notes=notes,
        verdicts=sorted(verdicts, key=lambda v: (v.step, v.robot_id)),
        lights=sorted(lights, key=lambda m: m['t']),
    )
    traj.steps[:] = steps
    traj.t[:] = [m.time for m in states]
    traj.positions[:] = np.stack([np.column_stack((m.x, m.y)) for m in states])
    traj.velocities[:] = np.stack([np.column_stack((m.vx, m.vy)) for m in states])
    traj.status[:] = np.array([m.status for m in states], dtype=np.int8)
    c = dict(zip(COMMAND_COLUMNS, commands.T, strict=True))
    s = np.searchsorted(traj.steps, c['step'])
    s_ok = s < len(steps)
    s_ok[s_ok] = traj.steps[s[s_ok]] == c['step'][s_ok]
    index_of = np.full(int(max(ids.max(), robots.max(initial=0))) + 1, -1)
    index_of[ids] = np.arange(len(ids))
    i = index_of[robots]
    # not: a command for a state that did not reach the disk, or one the world did not take
    keep = s_ok & (i >= 0) & accepted_commands(c, robots, order, games[0], found.fault_order)
    s, i = s[keep], i[keep]
    for name in ('mode', 'qp_status', 'qp_iterations', 'light', 'phase', 'solve_time', 'act_time'):
        getattr(traj, name)[s, i] = c[name][keep]
    traj.u[s, i] = np.column_stack((c['ux'][keep], c['uy'][keep]))
    traj.u_nominal[s, i] = np.column_stack((c['ux_nominal'][keep], c['uy_nominal'][keep]))
    traj.h[s, i] = np.column_stack([c[name][keep] for name in H_FIELDS])
    return traj


def accepted_commands(c: dict, robots, order, game_id: int, fault_order: dict) -> np.ndarray:
    """Which recorded commands the world took, as it takes them (world_node._on_command): on
    each robot's topic (``robots``), of the game's own, the first one of each step is taken if it
    claims that robot, has a finite u and comes before the robot's FAULT verdict in the bag
    (``order``, ``fault_order``: positions in the bag, as the world recorded them). So a command
    of a robot the world had already faulted (it came too late), the second command of a step,
    and a command refused are not taken."""
    robots = np.asarray(robots, dtype=np.int64)
    ours = np.flatnonzero((c['game_id'] == game_id) | np.isnan(c['game_id']))  # NaN: an older bag
    key = robots[ours] * (int(c['step'].max(initial=0)) + 1) + c['step'][ours].astype(np.int64)
    first = np.zeros(len(robots), bool)
    first[ours[np.unique(key, return_index=True)[1]]] = True  # of each robot and step
    fault_of = np.full(int(max(robots.max(initial=0), *fault_order, 0)) + 1, np.inf)
    fault_of[list(fault_order)] = list(fault_order.values())
    fault = fault_of[robots]
    return (
        first
        & (c['id'] == robots)
        & np.isfinite(c['ux'])
        & np.isfinite(c['uy'])
        & (np.asarray(order) < fault)
    )


#: What a Trajectory keeps of each Command (act_time: NaN in bags from before it existed).
COMMAND_COLUMNS = (
    'game_id',
    'step',
    'id',
    'ux',
    'uy',
    'ux_nominal',
    'uy_nominal',
    'mode',
    'qp_status',
    'qp_iterations',
    'light',
    'phase',
    'solve_time',
    'act_time',
    *H_FIELDS,
)


class _Messages:
    """The messages of a game a bag holds, decoded topic by topic. Of the commands (N per step)
    only COMMAND_COLUMNS are kept, as float64 (exact for every integer field), 8 bytes each:
    the decoded messages of a 456-robot game would take gigabytes."""

    def __init__(self):
        self.states, self.verdicts, self.lights = [], [], []
        self._commands = array('d')
        self._robots, self._order = array('q'), array('q')  # each command's topic, bag position
        self.fault_order = {}  # robot id -> bag position of its FAULT verdict
        self._taken = 0
        self.scenario_yaml = None

    def command_columns(self) -> tuple:
        """(commands, len(COMMAND_COLUMNS)), the robot of each one's topic, and each one's
        position in the bag."""
        columns = np.frombuffer(self._commands, float).reshape(-1, len(COMMAND_COLUMNS))
        return columns, np.frombuffer(self._robots, np.int64), np.frombuffer(self._order, np.int64)

    def take(self, store, raw) -> None:
        self._taken += 1
        robot = topics.robot_of_command_topic(raw.topic)
        if raw.topic == topics.STATE.name:
            self.states.append(store.deserialize_cdr(raw.data, raw.msgtype))
        elif robot is not None:
            c = store.deserialize_cdr(raw.data, raw.msgtype)
            self._commands.extend([getattr(c, name, np.nan) for name in COMMAND_COLUMNS])
            self._robots.append(robot)
            self._order.append(self._taken)
        elif raw.topic == topics.VERDICTS.name:
            v = store.deserialize_cdr(raw.data, raw.msgtype)
            self.verdicts.append(
                Verdict(
                    int(v.id),
                    int(v.kind),
                    _seconds(v.header.stamp),
                    int(v.step),
                    float(v.speed),
                    v.reason,
                )
            )
            if v.kind == VerdictKind.FAULT:
                self.fault_order.setdefault(int(v.id), self._taken)
        elif raw.topic == topics.LIGHT.name:
            m = store.deserialize_cdr(raw.data, raw.msgtype)
            self.lights.append(
                {
                    't': _seconds(m.header.stamp),
                    'state': m.state,
                    'phase': m.phase,
                    'phase_start': m.phase_start,
                    'next_change': m.next_change,
                }
            )
        elif raw.topic == topics.SCENARIO.name:
            self.scenario_yaml = store.deserialize_cdr(raw.data, raw.msgtype).data


def light_at(traj: Trajectory, t: float):
    """The last light the doll published at or before t (None before the first one)."""
    current = None
    for light in traj.lights:
        if light['t'] <= t + 1e-9:
            current = light
        else:
            break
    return current
