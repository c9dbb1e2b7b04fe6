"""The world node: ground truth, simulation time, the referee, in lock-step with the players.

One step k: publish /clock = t_k and /world/state for step k; wait until every robot not
eliminated has sent its command for step k on /player_NN/cmd (or the wall-clock
`step_timeout` passes: each missing robot gets a FAULT verdict and, from then on, the
core's fault policy, maximum braking, every step without being waited for); integrate with
the true kappa_i (which no player ever sees), run the referee, publish the verdicts; go to
step k+1. Nothing runs on timers in simulation
time, so a game is deterministic and runs as fast as the machine allows, unless
`realtime_factor` paces it against the wall clock.
"""

import functools
import math
import secrets
import time

import numpy as np
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from visualization_msgs.msg import MarkerArray

from rlgl_doll import topics
from rlgl_doll.cdr import Codec
from rlgl_doll.doll_node import stamp_of
from rlgl_doll.entry import run_node, startup_parameter
from rlgl_doll.qos import qos
from rlgl_msgs.msg import Command, GameStats, PlayerFailure, Verdict, WorldState
from rlgl_world.core.engine import World
from rlgl_world.core.referee import Status
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.core.scenario_message import scenario_message
from rlgl_world.core.summary import SummaryBuilder, chunk_states, format_summary
from rlgl_world.ros.markers import GameMarkers

# /world/state out and Command in as CDR bytes (rlgl_doll.cdr: the graph's main cost otherwise).
STATE_CODEC = Codec(WorldState)
COMMAND_CODEC = Codec(Command)
#: What the world does not read of a Command (the recorder keeps its bytes whole).
UNREAD_COMMAND_FIELDS = frozenset({'pair_ids', 'pair_h', 'pair_is_obstacle'})
CLOCK_CODEC = Codec(Clock)
STATS_CODEC = Codec(GameStats)
#: What the world sends each step; with the commands it hears, what it hands to on_message.
SENT_EACH_STEP = (topics.CLOCK, topics.STATE, topics.VERDICTS, topics.MARKERS, topics.STATS)
STATS_LATENCY = 0.25  # wall seconds at most between a state and its /world/stats


class WorldNode(Node):
    def __init__(self, **kwargs):
        super().__init__('world', **kwargs)
        scenario_file = startup_parameter(self, 'scenario_file', '')
        self.step_timeout = startup_parameter(self, 'step_timeout', 10.0)
        self.realtime_factor = startup_parameter(self, 'realtime_factor', 0.0)
        self.autostart = startup_parameter(self, 'autostart', True)
        # Simulation seconds between two /world/markers (visualization only; 0: none).
        self.marker_period = startup_parameter(self, 'marker_period', 0.1)
        # Who must hear /world/state before step 0: every player, plus e.g. a recorder.
        self.extra_state_subscribers = startup_parameter(self, 'extra_state_subscribers', 0)
        if not 0 < self.step_timeout < math.inf:  # NaN too: a deadline that never passes
            raise ValueError(f'world: step_timeout = {self.step_timeout!r} must be > 0 s, finite')
        if not 0 <= self.realtime_factor < math.inf:
            raise ValueError(
                f'world: realtime_factor = {self.realtime_factor!r} must be >= 0 (0: no pacing)'
            )
        self.scenario = load_scenario(scenario_file or None)
        self.game_id = startup_parameter(self, 'game_id', 0) or secrets.randbits(32) or 1
        self.foreign_commands = 0  # commands of another game heard on this domain
        self.world = World(self.scenario)
        self.summary = SummaryBuilder(
            self.scenario, self.world.ids, [r.speed_limit for r in self.scenario.robots()]
        )
        self._published_state = (
            None  # (step, t, positions, velocities, status) of the last state published
        )
        # The summary takes the states a chunk at a time: one pass per chunk, where one per step
        # cost the world 0.65 ms a step at N = 22 (with the arrays of before pair_minima).
        # /world/stats follows in bursts, at least every STATS_LATENCY wall seconds, so that a
        # live view stays current.
        self._chunk = min(topics.STATS.depth, chunk_states(self.world.n))
        self._unsummarized = []  # (published state, QP status of its commands or None)
        self._summarized_at = time.monotonic()
        self.started = self.done = False
        self.published = {topic.name: 0 for topic in SENT_EACH_STEP}  # messages sent per topic
        # on_message(topic name, CDR bytes), if set, sees every message the world sends on
        # SENT_EACH_STEP and every command it hears, as it is sent or heard: a recorder in this
        # process takes them so, without a second delivery by DDS (the launcher's does).
        self.on_message = None
        self._newly_faulted = {}  # robot id -> why its player failed, applied at the next step
        self.last_published = (0, 0.0)  # (step, t) of the latest state sent
        self.on_step = None  # optional callback(world) after every step, for progress display

        self._clock_pub = self.create_publisher(Clock, topics.CLOCK.name, qos(topics.CLOCK))
        self._state_pub = self.create_publisher(WorldState, topics.STATE.name, qos(topics.STATE))
        self._verdict_pub = self.create_publisher(
            Verdict, topics.VERDICTS.name, qos(topics.VERDICTS)
        )
        self._scenario_pub = self.create_publisher(
            String, topics.SCENARIO.name, qos(topics.SCENARIO)
        )
        # Now, not at start: players on other hosts make their nodes from it before joining.
        self._scenario_pub.publish(String(data=scenario_message(self.scenario, self.game_id)))
        self._marker_pub = self.create_publisher(
            MarkerArray, topics.MARKERS.name, qos(topics.MARKERS)
        )
        self._stats_pub = self.create_publisher(GameStats, topics.STATS.name, qos(topics.STATS))
        self._markers = GameMarkers(self.scenario)
        self._marker_every = (
            max(1, round(self.marker_period / self.scenario.dt)) if self.marker_period > 0 else 0
        )
        self._player_namespaces = {topics.namespace_of(int(rid)) for rid in self.world.ids}
        self._cmd_subs = [
            self.create_subscription(
                Command,
                topics.command_topic(int(rid)).name,
                functools.partial(self._on_command_data, int(rid)),
                qos(topics.command_topic(int(rid))),
                raw=True,
            )
            for rid in self.world.ids
        ]
        self.create_subscription(
            PlayerFailure,
            topics.PLAYER_FAILURES.name,
            self._on_player_failure,
            qos(topics.PLAYER_FAILURES),
        )
        self._id_list = [int(rid) for rid in self.world.ids]
        self._command_names = {rid: topics.command_topic(rid).name for rid in self._id_list}
        self._index = {rid: i for i, rid in enumerate(self._id_list)}
        self._ids = np.asarray(self.world.ids, np.uint16)
        self._accel_limits = np.asarray(self.world.accel_limits, float)
        self._speed_limits = np.array([spec.speed_limit for spec in self.scenario.robots()])
        self._radii = np.full(self.world.n, float(self.scenario.radius))
        self._answers = {}  # robot index -> (ux, uy, qp_status) of its command for this step
        self._waiting = set()
        self._deadline = None
        self._release_at = None  # wall time at which the next step may be published (pacing)
        self._wall_start = None
        self.create_timer(0.005, self._tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))

    # -- readiness -------------------------------------------------------------------
    def players_connected(self) -> bool:
        """The doll is up, every player's command topic has a publisher, every player hears the
        state (by its namespace: a count of the state's readers would let another reader, such
        as a viewer, stand in for a player whose subscription is not matched yet, and step 0,
        which is not latched, would never reach it)."""
        if not (
            self.count_publishers(topics.LIGHT.name) > 0
            and all(sub.get_publisher_count() > 0 for sub in self._cmd_subs)
            and self._state_pub.get_subscription_count()
            >= self.world.n + self.extra_state_subscribers
        ):
            return False
        hearing = {
            info.node_namespace
            for info in self.get_subscriptions_info_by_topic(topics.STATE.name)
            if info.node_name == 'player'
        }
        return self._player_namespaces <= hearing

    def start(self) -> None:
        if self.started:
            return
        self.started = True
        self._wall_start = time.monotonic()
        self._publish_step()

    # -- the lock-step ---------------------------------------------------------------
    def _publish_step(self) -> None:
        w = self.world
        stamp = stamp_of(w.t)
        self._send(self._clock_pub, topics.CLOCK, CLOCK_CODEC.encode({'clock': stamp}))
        state = {
            'header': {'stamp': stamp, 'frame_id': ''},
            'game_id': self.game_id,
            'step': w.step_index,
            'time': w.t,
            'game_over': self.done,
            'id': self._ids,
            'x': w.positions[:, 0],
            'y': w.positions[:, 1],
            'vx': w.velocities[:, 0],
            'vy': w.velocities[:, 1],
            'status': w.status,
            'accel_limit': self._accel_limits,
            'speed_limit': self._speed_limits,
            'radius': self._radii,
        }
        self._send(self._state_pub, topics.STATE, STATE_CODEC.encode(state))
        self.last_published = (w.step_index, w.t)
        self._published_state = (
            w.step_index,
            w.t,
            w.positions.copy(),
            w.velocities.copy(),
            w.status.copy(),
        )
        if self._marker_every and (w.step_index % self._marker_every == 0 or self.done):
            green = self.scenario.schedule.phase_at(w.t).green
            self._send(
                self._marker_pub,
                topics.MARKERS,
                self._markers(w.positions, w.status, green, stamp),
            )
        if self.done:
            # No player answers the final state: summarized (and its stats sent) right away.
            self._keep_published_state(None)
            self._summarize()
            return
        self._answers.clear()
        # Faulted robots are braked by the world and no longer waited for.
        live = (w.status != Status.ELIMINATED) & (w.status != Status.FAULT)
        self._waiting = {
            rid for rid, waits in zip(self._id_list, live.tolist(), strict=True) if waits
        } - set(self._newly_faulted)
        self._deadline = time.monotonic() + self.step_timeout
        # Nobody to wait for (every live robot faulted): _tick advances, not a recursion per step.

    def publish_pending(self) -> None:
        """The state of a step taken and held back by pacing, published now: a game stopped
        in that wait (Ctrl-C) ends with the state its sent verdicts judge."""
        if self._release_at is not None and not self.done:
            self._release_at = None
            self._publish_step()

    def wait_for_delivery(self, timeout: float) -> bool:
        """Block until every reader has acknowledged what the world sent, or timeout seconds
        pass: players on another host end on the final state, which a world destroyed at once
        may never deliver. False on timeout."""
        deadline = time.monotonic() + max(0.0, timeout)
        acked = [
            # every one waited for, within the one deadline (all() would stop at the first late)
            publisher.wait_for_all_acked(Duration(seconds=max(0.0, deadline - time.monotonic())))
            for publisher in (self._state_pub, self._verdict_pub, self._stats_pub)
        ]
        return all(acked)

    def _send(self, publisher, topic, data: bytes) -> None:
        publisher.publish(data)
        self.published[topic.name] += 1
        if self.on_message is not None:
            self.on_message(topic.name, data)

    def _on_command_data(self, robot_id: int, data: bytes) -> None:
        if self.on_message is not None:
            self.on_message(self._command_names[robot_id], data)
        try:
            msg = COMMAND_CODEC.decode(data, skip=UNREAD_COMMAND_FIELDS)
        except ValueError as exc:
            msg = None
            reason = str(exc)
        if msg is None:
            if not self.done and robot_id in self._waiting:
                self.get_logger().error(
                    f'step {self.world.step_index}: refusing the command on '
                    f'{topics.command_topic(robot_id).name} ({reason}): fault policy from now on'
                )
                self._newly_faulted[robot_id] = f'refused command ({reason})'
                self._answered(robot_id)
            return
        self._on_command(robot_id, msg)

    def _on_command(self, robot_id: int, msg) -> None:
        """A command on /player_NN/cmd drives robot NN only, whatever id it claims."""
        if msg.game_id != self.game_id:
            self.foreign_commands += 1
            if self.foreign_commands == 1:
                self.get_logger().error(
                    f'commands of another game (game_id {msg.game_id}) on this ROS domain: '
                    f'ignored; give each game its own ROS_DOMAIN_ID'
                )
            return
        if self.done or msg.step != self.world.step_index or robot_id not in self._waiting:
            # an answer to a step already closed (late after a fault), or to the final state
            return
        if msg.id != robot_id or not (math.isfinite(msg.ux) and math.isfinite(msg.uy)):
            self.get_logger().error(
                f'step {msg.step}: refusing the command on {topics.command_topic(robot_id).name} '
                f'(id {msg.id}, u = ({msg.ux}, {msg.uy})): fault policy from now on'
            )
            self._newly_faulted[robot_id] = (
                f'refused command (id {msg.id}, u = ({msg.ux}, {msg.uy}))'
            )
        else:
            self._answers[self._index[robot_id]] = (msg.ux, msg.uy, msg.qp_status)
        self._answered(robot_id)

    def _answered(self, robot_id: int) -> None:
        self._waiting.discard(robot_id)
        if not self._waiting:
            self._advance()

    def _advance(self) -> None:
        w = self.world
        u, qp_status = np.zeros((w.n, 2)), np.full(w.n, -1)
        if self._answers:  # one assignment per column, not one per robot
            index = list(self._answers)
            u[index, 0], u[index, 1], qp_status[index] = zip(*self._answers.values())
        self._keep_published_state(qp_status)
        if (
            len(self._unsummarized) >= self._chunk
            or time.monotonic() - self._summarized_at >= STATS_LATENCY
        ):
            self._summarize()
        verdicts = w.step(u, faulted=self._newly_faulted)
        self.summary.add_verdicts(verdicts)
        self._newly_faulted = {}
        # Sent at once, not with the next state (which pacing may hold back): a command that
        # comes after its robot's FAULT verdict in the bag was not taken (recording.py).
        for v in verdicts:
            out = Verdict(id=v.robot_id, kind=v.kind, step=v.step, speed=v.speed, reason=v.reason)
            out.header.stamp = stamp_of(v.t)
            self._send(self._verdict_pub, topics.VERDICTS, serialize_message(out))
            if v.kind != Verdict.FINISHED:
                self.get_logger().info(f'robot {v.robot_id}: {v.reason} (t = {v.t:.2f} s)')
        self._waiting = set()
        self.done = w.game_over()
        if self.on_step is not None:
            self.on_step(w)
        if self.realtime_factor > 0 and not self.done:
            self._release_at = self._wall_start + w.t / self.realtime_factor
        else:
            self._publish_step()

    def _keep_published_state(self, qp_status) -> None:
        """The last published state, with the QP status of the commands that answered it, waits
        for the summary's next chunk."""
        if self._published_state is not None:
            self._unsummarized.append((self._published_state, qp_status))
            self._published_state = None

    def _summarize(self, publish: bool = True) -> None:
        """The states kept so far go to the summary; their minima, computed on the way, go out
        on /world/stats (if publish), one message per state."""
        self._summarized_at = time.monotonic()
        if not self._unsummarized:
            return
        kept, self._unsummarized = self._unsummarized, []
        steps, t, P, V, status = (np.array(column) for column in zip(*(s for s, _ in kept)))
        no_answer = np.full(self.world.n, -1)
        qp_status = np.array([no_answer if q is None else q for _, q in kept])
        minima = self.summary.add(steps, t, P, V, status, qp_status)
        if not publish:
            return
        counts = {
            kind: np.count_nonzero(status == value, axis=1).tolist()
            for kind, value in (
                ('playing', Status.PLAYING),
                ('eliminated', Status.ELIMINATED),
                ('finished', Status.FINISHED),
            )
        }
        for c in range(len(steps)):
            stats = {
                'header': {'stamp': stamp_of(float(t[c])), 'frame_id': ''},
                'game_id': self.game_id,
                'step': int(steps[c]),
                'min_h1': float(minima.h1[c]),
                'min_h2': float(minima.h2[c]),
                'min_h3': float(minima.h3[c]),
                'min_h4': float(minima.h4[c]),
                'min_distance': float(minima.distance[c]),
                **{kind: count[c] for kind, count in counts.items()},
            }
            self._send(self._stats_pub, topics.STATS, STATS_CODEC.encode(stats))

    def game_summary(self, source: str = 'world node') -> dict:
        """The summary (core.summary) of the game so far, its last published state included.

        Called also after the node is destroyed (a game ended by Ctrl-C): publishes nothing."""
        self._keep_published_state(None)
        self._summarize(publish=False)
        return self.summary.summary(source=source)

    def _on_player_failure(self, msg: PlayerFailure) -> None:
        if msg.game_id == self.game_id and self.fault([msg.id], msg.reason):
            self.get_logger().error(f'robot {msg.id}: {msg.reason}: fault policy from now on')

    def fault(self, robot_ids, reason: str) -> list[int]:
        """Fault these robots at once (their player reported its failure, or the launcher saw
        their process end): FAULT verdicts with the reason at this step, and the step goes on
        without waiting for them. Returns those it faults (none once the game is over, nor one
        eliminated or faulted already)."""
        faulted = []
        for rid in robot_ids:
            rid = int(rid)
            if (
                not self.done
                and rid in self._index
                and self.world.status[self._index[rid]] not in (Status.ELIMINATED, Status.FAULT)
                and rid not in self._newly_faulted
            ):
                self._newly_faulted[rid] = reason
                self._waiting.discard(rid)
                faulted.append(rid)
        return faulted

    def _tick(self) -> None:
        now = time.monotonic()
        if not self.started:
            if self.autostart and self.players_connected():
                self.start()
        elif self._release_at is not None and now >= self._release_at:
            self._release_at = None
            self._publish_step()
        elif not self._waiting and not self.done and self._release_at is None:
            self._advance()
        elif self._waiting and now > self._deadline:
            self.get_logger().warning(
                f'step {self.world.step_index}: no command in {self.step_timeout} s '
                f'from robot(s) {sorted(self._waiting)}: fault policy from now on'
            )
            for rid in self._waiting:
                self._newly_faulted[rid] = f'no command in {self.step_timeout:g} s'
            self._advance()


#: Wall seconds a world run alone (ros2 run) gives its final messages to reach every reader.
DELIVERY_TIMEOUT = 5.0


def finish(node: WorldNode) -> None:
    """The end of a world run alone: its final state, verdicts and stats delivered (a node
    destroyed at once may never send them: players elsewhere would not hear the game end),
    then the summary logged."""
    if not node.wait_for_delivery(DELIVERY_TIMEOUT):
        node.get_logger().warning(
            f'the final messages were not acknowledged by every reader in {DELIVERY_TIMEOUT:g} s'
        )
    for line in format_summary(node.game_summary()).splitlines():
        node.get_logger().info(line)


def main(args=None):
    return run_node(WorldNode, args, until=lambda node: node.done, after=finish)
