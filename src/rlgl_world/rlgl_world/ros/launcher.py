"""The launcher: plays one game through the ROS 2 node graph and records it to a bag.

It writes the game's ROS parameter file (one section per node, the standard
`--ros-args --params-file` format), starts the doll, the world, the recorder and the
players with rclpy executors, in this process or with the players spread over several
processes (DDS carries the game across them), waits until every node is connected,
runs the lock-step to the end, reporting progress, closes the bag and prints a summary.
Ctrl-C ends the game early and still closes the bag.

`./rlgl run` and `ros2 run rlgl_world game` both come here.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import datetime
import fcntl
import os
import re
import secrets
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions

from rlgl_doll import topics
from rlgl_doll.doll_node import DollNode, light_message
from rlgl_doll.topics import namespace_of
from rlgl_player.player_node import PlayerNode
from rlgl_world.core.scenario import Scenario
from rlgl_world.core.scenario_file import scenario_to_yaml
from rlgl_world.core.summary import format_summary
from rlgl_world.ros.spinner import Spinner

# Wall seconds for every node to discover every other one: a base, and more per robot (each
# adds endpoints that every participant must discover; 456 robots in two processes took 5-6 s
# here at fde042d, about 150 s with the endpoints players had before).
CONNECT_TIMEOUT = 60.0
CONNECT_TIMEOUT_PER_ROBOT = 0.5
JOIN_TIMEOUT = 120.0  # wall seconds for players on other hosts to join (--join-timeout)
SETTLE_TIME = 1.0  # wall seconds after connecting in which another game on the domain may show up


def parameters_file(
    scenario: Scenario,
    scenario_path: Path,
    step_timeout: float,
    realtime_factor: float,
    game_id: int,
) -> dict:
    """The ROS parameters of every node of a game, keyed by fully qualified node name.

    World and players get the game's id: a player left to pick the first id it hears could
    join another game running on the domain. No node of a game sets use_sim_time: the doll
    reads /clock itself (use_sim_time would add rclpy's own /clock subscription: a second
    delivery every step, and its callback alone took 11 us a step by timers), players act on each
    state's own time (N more /clock subscribers would cost the world a delivery to each of them
    every step), and the recorder stamps each message with the time the message carries.
    """
    params = {
        '/doll': {
            'ros__parameters': {
                'green_times': list(scenario.schedule.green),
                'red_times': list(scenario.schedule.red),
            }
        },
        '/world': {
            'ros__parameters': {
                'scenario_file': str(scenario_path),
                'step_timeout': step_timeout,
                'realtime_factor': realtime_factor,
                'autostart': False,
                'game_id': game_id,
            }
        },
    }
    params.update(player_sections(scenario, game_id))
    return params


def player_sections(scenario: Scenario, game_id: int, robot_ids=None) -> dict:
    """The players' part of parameters_file: every player, or those of robot_ids.

    Players start no ~/get_type_description service (rclpy's, on by default): its two endpoints
    are a quarter of a player's, and Fast DDS matches every endpoint made or destroyed against
    the others (making, connecting and destroying 456 players: 32 against 25 s, measured). The
    world and the doll keep theirs."""
    return {
        f'{namespace_of(player.robot_id)}/player': {
            'ros__parameters': {
                **dataclasses.asdict(player),
                'game_id': game_id,
                'start_type_description_service': False,
            }
        }
        for player in scenario.player_params()
        if robot_ids is None or player.robot_id in robot_ids
    }


class StopRequested(Exception):
    """Ctrl-C or SIGTERM arrived: the game ends early, its bag closed. Its message is the
    signal's name."""

    @property
    def signum(self) -> int:
        return signal.Signals[self.args[0]].value


class StopSignals:
    """Ctrl-C and SIGTERM ask for a clean stop, also when SIGINT came in ignored (a shell without
    job control starts background jobs that way). The handler only records the signal and the
    spin loops check it between spins (check()): an exception raised from the handler could land
    inside a callback rclpy is passing to or from C++, which then fails with a pybind11 error
    ('Unable to convert call argument', seen) instead of stopping cleanly.
    """

    received: int | None = None

    @classmethod
    def install(cls) -> None:
        for signum in (signal.SIGINT, signal.SIGTERM):
            signal.signal(signum, cls._record)

    @classmethod
    @contextlib.contextmanager
    def installed(cls):
        """install() for the block; after it, the handlers of before and nothing received."""
        before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
        cls.received = None
        try:
            cls.install()
            yield
        finally:
            for signum, handler in before.items():
                signal.signal(signum, handler)
            cls.received = None

    @classmethod
    def _record(cls, signum, _frame) -> None:
        cls.received = signum

    @classmethod
    def check(cls) -> None:
        if cls.received is not None:
            raise StopRequested(signal.Signals(cls.received).name)


def end_with_parent(parent_pid: int) -> bool:
    """Have the kernel send SIGTERM (a clean stop, see StopSignals) when the parent, process
    parent_pid, dies; False if it died before (this process was handed to another: init, or a
    subreaper).

    A check of os.getppid() in the spin loop is not enough: EventsExecutor.spin_once blocks
    past its timeout when no event comes, and none comes once the launcher is gone. The parent
    is named, not taken to be gone when the parent is pid 1: a launcher in a container is.
    """
    pr_set_pdeathsig = 1
    ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    return os.getppid() == parent_pid


def end_cause(returncode: int) -> str:
    """How a process ended, from its Popen returncode (minus the signal that killed it)."""
    if returncode >= 0:
        return f'exited with code {returncode}'
    try:
        return f'killed by {signal.Signals(-returncode).name}'
    except ValueError:
        return f'killed by signal {-returncode}'


def connect_timeout(n_robots: int) -> float:
    """Wall seconds a game of n_robots gets to connect: CONNECT_TIMEOUT and
    CONNECT_TIMEOUT_PER_ROBOT a robot."""
    return CONNECT_TIMEOUT + CONNECT_TIMEOUT_PER_ROBOT * n_robots


def connect_timeouts(n_robots: int, remote: bool, join_timeout: float) -> tuple[float, float]:
    """(graph, join): wall seconds the whole graph of a game gets to connect, and its remote
    players (if any) to join. A large game's own nodes need their connect_timeout however soon
    the remote ones join."""
    graph = connect_timeout(n_robots)
    return (max(graph, join_timeout), join_timeout) if remote else (graph, 0.0)


def split_players(ids, processes: int) -> list[list[int]]:
    """Players of process p (p = 0 is the launcher's own, with world, doll and recorder)."""
    return [[int(rid) for rid in ids[p::processes]] for p in range(processes)]


class Game:
    """The nodes of this process and the worker processes of one game."""

    def __init__(
        self,
        scenario: Scenario,
        out_dir: Path,
        processes: int,
        realtime_factor: float,
        step_timeout: float,
        workdir: Path,
        tap=None,
        remote_players=(),
    ):
        """tap: passed to the recorder, which calls it with every message it records.
        remote_players: robot ids whose players join from another host (`./rlgl players`)."""
        from rlgl_world.ros.recorder import BagRecorder
        from rlgl_world.ros.world_node import SENT_EACH_STEP, WorldNode

        scenario_path = workdir / 'scenario.yaml'
        scenario_to_yaml(scenario, scenario_path)
        self.params_file = workdir / 'params.yaml'
        self.params_file.write_text(
            yaml.safe_dump(
                parameters_file(
                    scenario,
                    scenario_path,
                    step_timeout,
                    realtime_factor,
                    secrets.randbits(31) + 1,
                ),
                sort_keys=False,
            )
        )
        self.scenario = scenario
        self.remote_players = sorted(int(rid) for rid in remote_players)
        self.workers, self.nodes, self.recorder = {}, [], None  # workers: Popen -> its robot ids
        self.context = Context()
        # rclpy's own handlers would shut the context down under our feet: StopSignals stops the
        # game.
        rclpy.init(
            args=['--ros-args', '--params-file', str(self.params_file)],
            context=self.context,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        self.executor = EventsExecutor(context=self.context)
        try:
            self.recorder_node = rclpy.create_node('recorder', context=self.context)
            self.nodes.append(self.recorder_node)
            self.topics = topics.game_topics(p.robot_id for p in scenario.player_params())
            # First, so that an existing recording is refused before anything starts.
            # The world hands the recorder what it sends and hears each step (world_node.py).
            fed = [t.name for t in SENT_EACH_STEP] + [
                t.name for t in self.topics if topics.robot_of_command_topic(t.name) is not None
            ]
            self.recorder = BagRecorder(self.recorder_node, out_dir, self.topics, tap=tap, fed=fed)
            self.world = WorldNode(context=self.context)
            self.world.on_message = self.recorder.record
            self.doll = DollNode(context=self.context)
            self.nodes += [self.world, self.doll]
            here = [
                p.robot_id for p in scenario.player_params() if p.robot_id not in remote_players
            ]
            groups = split_players(here, processes)
            self.nodes += [
                PlayerNode(namespace=namespace_of(rid), context=self.context) for rid in groups[0]
            ]
            for node in self.nodes:
                self.executor.add_node(node)
            for ids in filter(None, groups[1:]):  # each kept at once: close() ends them all
                command = [sys.executable, '-m', 'rlgl_world.ros.worker', ','.join(map(str, ids))]
                command += [str(self.params_file), str(os.getpid())]
                self.workers[subprocess.Popen(command)] = ids
            self._watched = dict(self.workers)  # the workers not yet seen to end
        except BaseException:
            self.close()
            raise

    def recorder_connected(self) -> bool:
        return all(self.recorder_node.count_publishers(t.name) > 0 for t in self.topics)

    def other_game_running(self) -> bool:
        """Another game on this ROS domain: a second world, or commands of another game heard.

        Games do not steer each other (game_id), but they would share every topic and bag."""
        return (
            self.recorder_node.count_publishers(topics.STATE.name) > 1
            or self.world.foreign_commands > 0
        )

    def missing_remote_players(self) -> list[int]:
        return [
            rid
            for rid in self.remote_players
            if self.recorder_node.count_publishers(topics.command_topic(rid).name) == 0
        ]

    def connect(self, join_timeout: float = 0.0) -> None:
        """Wait for every node of the game, the remote players' up to join_timeout seconds
        (connect_timeouts)."""
        start = time.monotonic()
        graph_timeout, join_timeout = connect_timeouts(
            self.scenario.n_robots, bool(self.remote_players), join_timeout
        )
        domain = os.environ.get('ROS_DOMAIN_ID', '0')
        if self.remote_players:
            ids = ','.join(map(str, self.remote_players))
            print(
                f'rlgl: waiting up to {join_timeout:g} s for players {ids} to join: run '
                f'`./rlgl players {ids}` on their host, with ROS_DOMAIN_ID={domain}',
                file=sys.stderr,
                flush=True,
            )
        settled = None  # when the graph was first complete
        while settled is None or time.monotonic() < settled + SETTLE_TIME:
            if self.other_game_running():
                raise RuntimeError(
                    f'another game (or a bag play) is on ROS_DOMAIN_ID={domain}: '
                    f'run this one with another ROS_DOMAIN_ID'
                )
            if settled is None and self.world.players_connected() and self.recorder_connected():
                settled = time.monotonic()
            waited = time.monotonic() - start
            # Only until the graph is complete: one that completes in the last second settles.
            missing = self.missing_remote_players() if settled is None else []
            if missing and waited > join_timeout:
                raise RuntimeError(
                    f'players {missing} did not join within {join_timeout:g} s: run '
                    f'`./rlgl players {",".join(map(str, missing))}` on their host, with '
                    f'ROS_DOMAIN_ID={domain} and discovery reaching this host (README, '
                    f'"Players on other hosts")'
                )
            if settled is None and waited > graph_timeout:
                raise RuntimeError(
                    f'the node graph did not connect within {graph_timeout:g} s '
                    f'(players or recorder missing)'
                )
            for worker, ids in self.workers.items():
                if worker.poll() is not None:
                    raise RuntimeError(
                        f'the process of players {ids} {end_cause(worker.returncode)} '
                        f'before the game started'
                    )
            self.executor.spin_once(timeout_sec=0.05)
            StopSignals.check()
            self.recorder.check()

    def play(self, progress=None) -> None:
        """progress: called as progress.update(t, status, done) after every step."""

        spinner = Spinner(self.executor, self.recorder_node, period=0.05)

        def on_step(world):
            if progress is not None:
                progress.update(world.t, world.status, self.world.done)
            if self.world.done:
                spinner.wake()

        self.world.on_step = on_step
        self.world.start()
        watch_at = 0.0
        try:
            while not self.world.done:
                spinner.spin()
                StopSignals.check()
                self.recorder.check()  # a disk that filled up ends the game here
                if time.monotonic() >= watch_at:  # waitpid at 20 Hz, not once per message
                    watch_at = time.monotonic() + 0.05
                    self.watch_workers()
        except BaseException:  # a stop (Ctrl-C), a failed recording, ...
            self.world.publish_pending()
            raise
        self.drain()

    def watch_workers(self) -> None:
        """A worker process that ended mid-game has its robots faulted at once (the world would
        wait the step timeout for them), the reason naming how it ended."""
        for worker, ids in list(self._watched.items()):
            if worker.poll() is None:
                continue
            del self._watched[worker]
            cause = f'player process {worker.pid} {end_cause(worker.returncode)}'
            faulted = self.world.fault(ids, cause)  # not those out of the game already
            if faulted:
                print(
                    f'rlgl: {cause} mid-game: its robots {faulted} faulted',
                    file=sys.stderr,
                    flush=True,
                )

    def drain(self, timeout: float = 5.0) -> None:
        """Spin until the recorder holds every message the world published, and the light the
        doll announced for the final /clock (a phase may begin exactly at the game's end); then
        wait until every reader has the world's last messages."""
        deadline = time.monotonic() + timeout
        final_light = light_message(self.scenario.schedule, self.world.last_published[1])
        while time.monotonic() < deadline:
            counts = self.recorder.counts
            if (
                all(counts[topic] >= n for topic, n in self.world.published.items())
                and self.doll.last == (final_light.phase, final_light.state)
                and counts[topics.LIGHT.name] >= self.doll.published
            ):
                break
            self.executor.spin_once(timeout_sec=0.05)
        self.world.wait_for_delivery(deadline - time.monotonic())

    def close(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
        for worker in self.workers:
            if worker.poll() is None:
                worker.send_signal(signal.SIGINT)
        for worker in self.workers:
            try:
                worker.wait(timeout=10)
            except subprocess.TimeoutExpired:
                worker.kill()
                worker.wait()  # reaped: no zombie left for the rest of the launcher's life
        for node in self.nodes:
            node.destroy_node()
        self.executor.shutdown()
        self.context.try_shutdown()


def security_settings(environ) -> tuple[str | None, str | None]:
    """(error, warning) about the ROS_SECURITY_* variables, as rcl (Jazzy) reads them, before
    anything starts: rcl turns security on only for ROS_SECURITY_ENABLE exactly 'true', enforces
    it only for ROS_SECURITY_STRATEGY exactly 'Enforce', and otherwise runs a node whose keystore
    or enclave is missing without security, silently. docs/security.md says what security does
    and does not do here (these Fast DDS wheels have no security plugins)."""
    enable = environ.get('ROS_SECURITY_ENABLE')
    if enable is None:
        return None, None
    if enable != 'true':
        if enable.strip().lower() in ('true', '1', 'yes', 'on'):
            return None, f"ROS_SECURITY_ENABLE={enable!r} is not 'true': security stays off"
        return None, None
    keystore = environ.get('ROS_SECURITY_KEYSTORE', '')
    if environ.get('ROS_SECURITY_STRATEGY') != 'Enforce':
        return None, (
            'ROS_SECURITY_ENABLE=true without ROS_SECURITY_STRATEGY=Enforce: a node whose '
            'keystore or enclave is missing runs without security, and says nothing; set '
            'ROS_SECURITY_STRATEGY=Enforce to refuse that'
        )
    if not keystore or not (Path(keystore) / 'enclaves').is_dir():
        return (
            f'ROS_SECURITY_STRATEGY=Enforce, but ROS_SECURITY_KEYSTORE={keystore!r} is not a '
            f'keystore (no enclaves/ folder in it): make one with `ros2 security '
            f'create_keystore` and `create_enclave` (docs/security.md)'
        ), None
    return None, None


def default_out_dir(scenario: Scenario) -> Path:
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    family = '' if scenario.barrier == 'paper' else f'_{scenario.barrier}'
    return Path('bags') / f'game_{stamp}_seed{scenario.seed}_n{scenario.n_robots}{family}'


@dataclasses.dataclass
class GameReport:
    scenario: Scenario
    out_dir: Path
    wall: float  # seconds from the first step to the end
    sim_time: float
    steps: int
    summary: dict  # core.summary of the game
    counts: dict  # messages recorded per topic
    interrupted: bool


def domain_lock_path(domain: str) -> Path:
    """The file whose lock a game on this ROS domain holds (domain_lock)."""
    return Path(os.environ.get('XDG_RUNTIME_DIR') or tempfile.gettempdir()) / (
        f'rlgl-ros-domain-{domain}.lock'
    )


LOCK_HOLDER = re.compile(r'(a game|a bag play) \(pid (\d+)\)')


def _lock_holder(text: str) -> str:
    """Who holds the lock, as its file says, if it says it and that process lives (the file is
    written just after it is locked, and may lie in a shared /tmp)."""
    found = LOCK_HOLDER.fullmatch(text.strip())
    if found is not None:
        try:
            os.kill(int(found.group(2)), 0)
        except PermissionError:  # another user's: it lives
            return found.group(0)
        except (OSError, OverflowError):
            pass
        else:
            return found.group(0)
    return 'another game or bag play'


def domain_lock(holder: str = 'a game'):
    """Hold this host's lock of the ROS domain for as long as the returned file stays open;
    RuntimeError naming its holder if another process holds it. holder: what this process
    is, as whoever is refused is told ('a game', 'a bag play': a replay on a game's domain
    would drive its doll and players with the recorded /clock and light).

    DDS discovery of another game is not certain within a second or two (missed announcements are
    repeated only every 3 s, measured), so a game on this host is refused for sure by a lock;
    games on other hosts (possible only with a discovery range wider than LOCALHOST) are found
    by discovery as far as it goes (Game.other_game_running).
    """
    domain = os.environ.get('ROS_DOMAIN_ID', '0') or '0'
    lock = open(domain_lock_path(domain), 'a+', errors='replace')
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        lock.seek(0)
        held_by = _lock_holder(lock.read())
        lock.close()
        raise RuntimeError(
            f'{held_by} is running on ROS_DOMAIN_ID={domain} on this host: '
            f'run this one with another ROS_DOMAIN_ID'
        ) from None
    lock.truncate(0)
    lock.write(f'{holder} (pid {os.getpid()})')
    lock.flush()
    return lock


def play_game(
    scenario: Scenario,
    out_dir: Path,
    processes: int = 1,
    realtime_factor: float = 0.0,
    step_timeout: float = 10.0,
    progress=None,
    foxglove: tuple[str, int] | None = None,
    remote_players=(),
    join_timeout: float = JOIN_TIMEOUT,
) -> GameReport:
    """Play one game through the node graph, recorded to out_dir; Ctrl-C ends it early, bag
    closed. An out_dir where no bag can be written is refused (OSError) before anything starts;
    a write that fails mid-game (disk full) ends the game with RecordingFailed, the bag readable
    up to its last flush.

    progress: called with the game's duration, makes what Game.play reports each step to
    (None: nothing shown). foxglove: (host, port) to serve the game live on while it plays;
    the server starts first, so a busy port refuses the game before anything is recorded,
    and stops when the game ends. remote_players: robot ids played on another host, waited
    for up to join_timeout seconds.
    """
    from rlgl_world.ros.recorder import check_out_dir

    check_out_dir(out_dir)
    with contextlib.ExitStack() as stack:
        stack.enter_context(domain_lock())
        workdir = stack.enter_context(tempfile.TemporaryDirectory(prefix='rlgl-'))
        tap = None
        if foxglove is not None:
            tap = stack.enter_context(serve_live(scenario, foxglove)).log
        game = Game(
            scenario,
            out_dir,
            processes,
            realtime_factor,
            step_timeout,
            Path(workdir),
            tap=tap,
            remote_players=remote_players,
        )
        interrupted, shown = False, None
        wall0 = time.monotonic()
        try:
            game.connect(join_timeout)
            wall0 = time.monotonic()
            if progress is not None:
                shown = progress(scenario.duration)
            game.play(shown)
        except StopRequested:
            interrupted = True
        finally:
            if shown is not None:
                shown.close()
            wall = time.monotonic() - wall0
            game.close()
    game.recorder.check()  # also when only the bag's footer or metadata.yaml could not be written
    return GameReport(
        scenario,
        out_dir,
        wall,
        game.world.last_published[1],  # what the bag and summary end with (a paced game
        game.world.last_published[0],  # stopped has stepped past it)
        game.world.game_summary(source=str(out_dir)),
        game.recorder.counts,
        interrupted,
    )


def serve_live(scenario: Scenario, address: tuple[str, int]):
    """The Foxglove server of a game's topics, fed by the recorder's tap (no extra DDS traffic)."""
    from rlgl_world.offline.bag_types import jazzy_typestore
    from rlgl_world.ros.foxglove_bridge import FoxgloveBridge, live_channels

    game_topics = topics.game_topics(p.robot_id for p in scenario.player_params())
    bridge = FoxgloveBridge(live_channels(game_topics, jazzy_typestore()), address)
    print(
        f'rlgl: Foxglove WebSocket server on {bridge.url} (in Foxglove: Open connection, '
        f'Foxglove WebSocket; layout docs/foxglove_layout.json)',
        file=sys.stderr,
        flush=True,
    )
    return bridge


def summary(report: GameReport) -> str:
    scenario = report.scenario
    lines = [
        f'{"INTERRUPTED at" if report.interrupted else "game over at"} t = {report.sim_time:.2f} '
        f's: '
        f'{scenario.n_robots} robots, seed {scenario.seed}'
    ]
    lines += format_summary(report.summary).splitlines()
    rate = report.sim_time / report.wall if report.wall > 0 else float('inf')
    lines.append(
        f'wall time {report.wall:.1f} s, real-time factor {rate:.1f}x '
        f'({report.steps / max(report.wall, 1e-9):.0f} steps/s)'
    )
    lines.append(
        f'bag: {report.out_dir} ({sum(report.counts.values())} messages on {len(report.counts)} '
        f'topics)'
    )
    return '\n'.join(lines)
