"""./rlgl bench: how fast a game runs in-process and through the node graph, side by side;
`./rlgl bench --soak`: whether many games in one process leak.

One run measures, each in a fresh process (so that peak memory is the run's own):
- paper_game: the default game (the paper's, 22 robots) through the full graph with recording,
  one process; engine: the same game in-process (the controller and world alone, no ROS);
  floor: the bare lock-step graph of the same shape (ros/floor.py), no computation at all;
- scaling: N = 22, 100, 456 (the field grows with N, scenario.field_for), through the graph with
  the players in one and in two processes, and in the engine. N = 22 plays the whole game;
  larger N a few seconds from t = 0 (100: 10 s, 456: 3 s), which is where the crowd is densest.
Per run: real-time factor (simulated over wall seconds: for the graph from its first step, for
the engine from the making of its players, in both with the compiled kernels loaded before), the
players' act time (p50, p95 over every act: the engine times each act, a player node reports it
in Command.act_time), peak resident memory (every process's own high-water mark summed: the
launcher's, its worker's and the bag writer's; PeakMemory) and bag bytes per robot-step.
Machines here are shared and noisy, so the results are read as ratios of measurements taken in
one run, and every configuration is run --repeats times (default 3), in rounds, and reported by
its run of median real-time factor (with every run's rate in rtf_runs). The floor runs right
after the paper game in each round, and the game's rate over the floor's of the same round is
kept round by round (floor.paper_to_floor_runs, median paper_to_floor). Each round starts with
the machine's yardstick (a fixed loop of pure Python, alone and two at once: machine.yardstick),
which compares benches of different days. Each speed target (TARGETS) is judged on the results:
reached, missed, or not measured by this bench. The results are written with the machine's
description to bench/results.json (summarised in the README).

The soak plays short games back to back in this one process, engine games first and then
node-graph games (`play_game`, each with its own rclpy context, executor, nodes and bag), and
after each one measures the resident memory, the open file descriptors and the threads (the
kernel's count, so DDS's own threads too). The first game of each kind is the warm-up (imports,
caches, the first DDS participant); what grows after it is compared with stated bounds, and
the results go to bench/soak.json (summarised in the README). Exit 1 if a bound is exceeded.
"""

import argparse
import contextlib
import datetime
import gc
import json
import os
import platform
import select
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from rlgl_world.cli.options import number
from rlgl_world.core.engine import run_game
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.ros.launcher import StopSignals, end_cause, end_with_parent, play_game

#: What may grow from the end of the warm-up game to the end of the soak, per kind of game.
#: Memory: the allocator keeps freed pages and caches grow to their working size, so some
#: megabytes are no leak; a leak of a context, executor or node per graph game (each holds a
#: DDS participant: several MB and a dozen threads) would pass these at once.
SOAK_BOUNDS = {
    'engine': {'rss_mb': 5.0, 'fds': 0, 'threads': 0, 'ros_objects': 0},
    'graph': {'rss_mb': 8.0, 'fds': 0, 'threads': 0, 'ros_objects': 0},
}


def machine() -> dict:
    return {
        'cpus': os.cpu_count(),
        'python': platform.python_version(),
        'platform': platform.platform(),
    }


#: The machine's yardstick: a loop of pure Python that none of this project's code changes (the
#: floor moves with it), timed in fresh interpreters at the start of every round. The machines
#: here run at half their speed on some days, and two busy processes slow each other: benches of
#: different days compare through it (it samples a second of each round: compare medians).
YARDSTICK_ADDITIONS = 3_000_000
YARDSTICK_TRIES = 3  # the fastest try of each: noise only ever slows a run
_YARDSTICK = """
import sys, time
print('ready', flush=True)
if not sys.stdin.readline():
    sys.exit(0)  # the bench is gone
start = time.monotonic()
total = 0
for i in range(int(sys.argv[1])):
    total += i
print(start, time.monotonic(), flush=True)
"""


def yardstick_spans(copies: int, timeout: float = 60.0) -> list[tuple[float, float]]:
    """(start, end) on CLOCK_MONOTONIC of the yardstick's loop in each of `copies` fresh
    interpreters, released together once every one has started; RuntimeError saying how one
    failed."""
    runs = [
        subprocess.Popen(
            [sys.executable, '-c', _YARDSTICK, str(YARDSTICK_ADDITIONS)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(copies)
    ]
    deadline = time.monotonic() + timeout
    try:
        for run in runs:
            started, _, _ = select.select([run.stdout], [], [], timeout)
            line = run.stdout.readline() if started else ''
            if line != 'ready\n':
                run.kill()  # none if it ended already: then its end says how
                code = run.wait()
                cause = 'did not start' if code == -signal.SIGKILL else end_cause(code)
                raise RuntimeError(f'the yardstick loop {cause} (said {line!r})')
        for run in runs:
            with contextlib.suppress(BrokenPipeError):  # one gone already: its end says how
                run.stdin.write('\n')
                run.stdin.flush()
        outs = [run.communicate(timeout=max(0.0, deadline - time.monotonic()))[0] for run in runs]
    except subprocess.TimeoutExpired:
        raise RuntimeError(f'the yardstick loop did not end in {timeout:g} s') from None
    finally:
        for run in runs:
            if run.poll() is None:
                run.kill()
                run.wait()
            for pipe in (run.stdin, run.stdout):
                with contextlib.suppress(OSError):
                    pipe.close()
    spans = []
    for run, out in zip(runs, outs, strict=True):
        if run.returncode != 0:
            raise RuntimeError(f'the yardstick loop {end_cause(run.returncode)}')
        try:
            start, end = (float(value) for value in out.split())
        except ValueError:
            raise RuntimeError(f'the yardstick loop printed {out!r}, not its times') from None
        spans.append((start, end))
    return spans


def yardstick() -> dict:
    """alone_s: the loop alone; two_at_once_s: the slower of two run at once (a game in two
    processes waits on its slower one); each the fastest of YARDSTICK_TRIES tries."""

    def seconds(copies: int) -> float:
        return max(end - start for start, end in yardstick_spans(copies))

    return {
        'alone_s': min(seconds(1) for _ in range(YARDSTICK_TRIES)),
        'two_at_once_s': min(seconds(2) for _ in range(YARDSTICK_TRIES)),
    }


def process_usage() -> dict:
    """This process now: resident memory (MB), open file descriptors, threads (the kernel's
    count: DDS's threads too), Python's own threads, and the rclpy contexts, nodes and
    executors still alive (each game makes its own and must leave none behind)."""
    from rclpy.context import Context
    from rclpy.executors import Executor
    from rclpy.node import Node

    gc.collect()
    with open('/proc/self/status') as status:
        rss_kb = next(int(line.split()[1]) for line in status if line.startswith('VmRSS:'))
    return {
        'rss_mb': rss_kb / 1024.0,
        'fds': len(os.listdir('/proc/self/fd')),
        'threads': len(os.listdir('/proc/self/task')),
        'python_threads': threading.active_count(),
        'ros_objects': sum(isinstance(o, (Context, Executor, Node)) for o in gc.get_objects()),
    }


def soak(engine_games: int, graph_games: int, scenario, out: Path) -> int:
    samples = {'start': process_usage(), 'engine': [], 'graph': []}
    wall0 = time.monotonic()
    for k in range(engine_games):
        run_game(scenario)
        samples['engine'].append(process_usage())
        print(f'engine game {k + 1}/{engine_games}: {samples["engine"][-1]}', flush=True)
    with tempfile.TemporaryDirectory(prefix='rlgl-soak-') as tmp:
        for k in range(graph_games):
            play_game(scenario, Path(tmp) / f'game{k}')
            samples['graph'].append(process_usage())
            print(f'graph game {k + 1}/{graph_games}: {samples["graph"][-1]}', flush=True)
    wall = time.monotonic() - wall0
    growth, passed = {}, True
    for kind, bounds in SOAK_BOUNDS.items():
        series = samples[kind]
        if len(series) < 2:
            continue
        growth[kind] = {
            name: max(s[name] for s in series[1:]) - series[0][name] for name in bounds
        }
        growth[kind]['within_bounds'] = all(growth[kind][n] <= b for n, b in bounds.items())
        passed &= growth[kind]['within_bounds']
    results = {
        'date': datetime.datetime.now().isoformat(timespec='seconds'),
        'machine': machine(),
        'scenario': {'robots': scenario.n_robots, 'duration_s': scenario.duration},
        'games': {'engine': engine_games, 'graph': graph_games},
        'wall_s': wall,
        'bounds': SOAK_BOUNDS,
        'growth_after_warm_up': growth,
        'within_bounds': passed,
        'samples': samples,
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + '\n')
    print('\ngrowth after the first game of each kind (bounds in brackets):')
    for kind, g in growth.items():
        print(
            f'{kind:7s} memory {g["rss_mb"]:+.1f} MB [{SOAK_BOUNDS[kind]["rss_mb"]:g}], '
            f'fds {g["fds"]:+d}, threads {g["threads"]:+d}, rclpy objects {g["ros_objects"]:+d} '
            f'[0]: {"within" if g["within_bounds"] else "BEYOND the bounds"}'
        )
    print(f'\n{wall:.0f} s; written to {out}')
    return 0 if passed else 1


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog='rlgl bench', description=__doc__.split('\n\n')[0])
    parser.add_argument(
        '--robots', type=int, default=None, help='number of robots (default 22, with --soak 3)'
    )
    parser.add_argument(
        '--duration',
        type=float,
        default=None,
        help="simulated seconds of the paper game (default the scenario's, with --soak 3)",
    )
    parser.add_argument(
        '--out', help='results file (default bench/results.json, with --soak bench/soak.json)'
    )
    parser.add_argument(
        '--scaling',
        default='22,100,456',
        help='robot counts of the scaling runs (default 22,100,456)',
    )
    parser.add_argument(
        '--scaling-duration',
        type=number(above=True),
        help='simulated seconds of every scaling run (default: the whole game at 22 robots, '
        '10 s at 100, 3 s at 456)',
    )
    parser.add_argument(
        '--repeats',
        type=int,
        default=DEFAULT_REPEATS,
        help='runs of each configuration; each is reported by its median (default 3)',
    )
    parser.add_argument(
        '--soak', action='store_true', help='play many short games in this process, measure leaks'
    )
    parser.add_argument(
        '--engine-games', type=int, default=50, help='with --soak: engine games (default 50)'
    )
    parser.add_argument(
        '--graph-games', type=int, default=5, help='with --soak: node-graph games (default 5)'
    )
    args = parser.parse_args(argv)
    robots, duration = (3, 3.0) if args.soak else (22, None)
    robots = robots if args.robots is None else args.robots
    duration = duration if args.duration is None else args.duration
    try:
        if args.engine_games < 0 or args.graph_games < 0:
            raise ValueError('--engine-games and --graph-games must be >= 0')
        if args.repeats < 1:
            raise ValueError(f'--repeats {args.repeats}: must be >= 1')
        scenario = load_scenario(robots=robots, duration=duration)
    except ValueError as exc:
        print(f'rlgl bench: {exc}', file=sys.stderr)
        return 2
    if args.soak:
        return soak(
            args.engine_games, args.graph_games, scenario, Path(args.out or 'bench/soak.json')
        )

    try:
        scaling = [int(n) for n in args.scaling.split(',')]
        for n in scaling:
            load_scenario(robots=n, duration=1.0)
    except ValueError as exc:
        print(f'rlgl bench: --scaling {args.scaling}: {exc}', file=sys.stderr)
        return 2
    try:
        if args.scaling_duration is not None:  # every scaling run's scenario takes it
            load_scenario(duration=args.scaling_duration)
    except ValueError as exc:
        print(f'rlgl bench: --scaling-duration {args.scaling_duration}: {exc}', file=sys.stderr)
        return 2
    return speed(
        scenario,
        scaling,
        args.scaling_duration,
        args.repeats,
        Path(args.out or 'bench/results.json'),
    )


#: Simulated seconds of the scaling runs of more robots than the paper's game.
SCALING_SIM_S = {100: 10.0, 456: 3.0}
DEFAULT_REPEATS = 3


class PeakMemory:
    """Peak resident memory of this process and of each of its child processes (workers, the bag
    writer), summed. getrusage's RUSAGE_CHILDREN would not do: a child's ru_maxrss keeps the RSS
    it had as a fork of this process before its exec (the whole launcher), so each child's own
    high-water mark (VmHWM, which starts afresh at exec) is sampled every `period` seconds while
    the game plays."""

    def __init__(self, period: float = 0.5):
        self._children = {}  # pid -> the largest VmHWM seen, kB
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._sample, args=(period,), daemon=True)
        self._thread.start()

    def _sample(self, period: float) -> None:
        while not self._stop.wait(period):
            for task in Path('/proc/self/task').iterdir():
                with contextlib.suppress(OSError):
                    for pid in (task / 'children').read_text().split():
                        kb = _vm_hwm_kb(Path('/proc') / pid / 'status')
                        self._children[pid] = max(self._children.get(pid, 0), kb)

    def stop_kb(self) -> int:
        """Stop sampling; this process's peak plus every child's, kB."""
        self._stop.set()
        self._thread.join()
        return _vm_hwm_kb(Path('/proc/self/status')) + sum(self._children.values())


def _vm_hwm_kb(status: Path) -> int:
    """VmHWM of a /proc/<pid>/status, kB (0 for a process gone or a zombie)."""
    try:
        lines = status.read_text().splitlines()
    except OSError:
        return 0
    return next((int(line.split()[1]) for line in lines if line.startswith('VmHWM:')), 0)


def measure(mode: str, scenario, processes: int = 1) -> dict:
    """One run in this process: mode 'engine', 'graph' or 'floor'."""
    import numpy as np

    result = {'robots': scenario.n_robots, 'processes': processes, 'mode': mode}
    if mode == 'floor':
        from rlgl_world.ros.floor import floor_steps_per_second

        return {**result, 'rtf': floor_steps_per_second(scenario.n_robots) * scenario.dt}
    if mode == 'engine':
        from rlgl_player.controller import compile_step

        # the process's one-off load of the compiled kernels, outside the game's wall time
        # as in the graph (whose players load them before the first step)
        compile_step(scenario.barrier)
        memory = PeakMemory()
        game = run_game(scenario)
        wall, bag_bytes, peak_kb = game.wall_time, None, memory.stop_kb()
    else:
        from rlgl_world.offline import recording

        # Ctrl-C or SIGTERM stops the game between spins, and the folder goes with it
        with tempfile.TemporaryDirectory(prefix='rlgl-bench-') as tmp, StopSignals.installed():
            out = Path(tmp) / 'bag'
            memory = PeakMemory()
            wall = play_game(scenario, out, processes=processes).wall
            StopSignals.check()  # a game cut short is no measurement: StopRequested
            peak_kb = memory.stop_kb()  # the game's, before the bag is read back
            game = recording.load(out)
            robot_steps = scenario.n_robots * game.n_states
            bag_bytes = sum(f.stat().st_size for f in out.glob('*.mcap')) / robot_steps
    acts = game.act_time[np.isfinite(game.act_time)] * 1e6
    sim_s = float(game.t[-1])
    return {
        **result,
        'sim_s': sim_s,
        'wall_s': wall,
        'rtf': sim_s / wall,
        'act_us_p50': float(np.percentile(acts, 50)),
        'act_us_p95': float(np.percentile(acts, 95)),
        'peak_rss_mb': peak_kb / 1024.0,
        'bag_bytes_per_robot_step': bag_bytes,
    }


def _end_with_the_bench(bench_pid: int) -> None:
    """A measured run's process ends with the bench's (the kernel sends it SIGTERM)."""
    if not end_with_parent(bench_pid):
        os._exit(1)  # the bench was gone already


def _measure_in_child(mode: str, scenario, processes: int, bench_pid: int) -> dict:
    """measure() in the bench's child, which ends once the bench is gone, however its run
    ended: a pool's child would otherwise wait on for a next run that never comes."""
    try:
        return measure(mode, scenario, processes)
    finally:
        if os.getppid() != bench_pid:
            os._exit(1)


def measure_apart(mode: str, scenario, processes: int = 1) -> dict:
    """measure() in a fresh process of its own, which ends with this one: a SIGTERM to the
    bench alone must not leave a game playing on."""
    import concurrent.futures
    import multiprocessing

    print(
        f'{mode}: {scenario.n_robots} robots, {processes} process(es), '
        f'{scenario.duration:g} s ...',
        flush=True,
    )
    with concurrent.futures.ProcessPoolExecutor(
        1,
        mp_context=multiprocessing.get_context('spawn'),
        initializer=_end_with_the_bench,
        initargs=(os.getpid(),),
    ) as pool:
        return pool.submit(_measure_in_child, mode, scenario, processes, os.getpid()).result()


def median_run(runs: list[dict]) -> dict:
    """The run of median real-time factor (the lower one of an even count), with every run's
    rate in ``rtf_runs``."""
    rates = [r['rtf'] for r in runs]
    median = runs[rates.index(statistics.median_low(rates))]
    return {**median, 'rtf_runs': rates}


def speed(paper, scaling, scaling_duration, repeats: int, out: Path) -> int:
    """Every configuration measured `repeats` times, in rounds (each round measures every
    configuration once, so that a slow spell of the machine falls on all of them alike); each
    is reported by its run of median real-time factor."""
    wall0 = time.monotonic()
    configs = []  # (mode, scenario, processes)
    for n in scaling:
        if n == paper.n_robots:
            scenario = paper
        else:
            duration = scaling_duration or SCALING_SIM_S.get(n, max(3.0, min(20.0, 1000.0 / n)))
            scenario = load_scenario(robots=n, duration=duration)
        configs += [('graph', scenario, 1), ('graph', scenario, 2), ('engine', scenario, 1)]
    if paper.n_robots not in scaling:
        configs += [('graph', paper, 1), ('engine', paper, 1)]
    # the floor right after the paper game it is compared with, round by round: the machine's
    # speed drifts over minutes, and runs next to each other drift least
    configs.insert(configs.index(('graph', paper, 1)) + 1, ('floor', paper, 1))
    measured = [[] for _ in configs]
    yardsticks = []
    for round_ in range(repeats):
        print(f'round {round_ + 1} of {repeats}', flush=True)
        try:
            yardsticks.append(yardstick())
        except RuntimeError as exc:  # a measurement aside: the rounds go on without it
            print(f'round {round_ + 1}: no yardstick ({exc})', flush=True)
        for k, (mode, scenario, processes) in enumerate(configs):
            measured[k].append(measure_apart(mode, scenario, processes))
    results_of = {
        (mode, scenario.n_robots, processes): median_run(measured[k])
        for k, (mode, scenario, processes) in enumerate(configs)
    }
    game = results_of[('graph', paper.n_robots, 1)]
    engine = results_of[('engine', paper.n_robots, 1)]
    floor = results_of[('floor', paper.n_robots, 1)]
    game_runs, floor_runs = (
        measured[configs.index((mode, paper, 1))] for mode in ('graph', 'floor')
    )
    floor['paper_to_floor_runs'] = [
        g['rtf'] / f['rtf'] for g, f in zip(game_runs, floor_runs, strict=True)
    ]
    floor['paper_to_floor'] = statistics.median_low(floor['paper_to_floor_runs'])
    alone, two_at_once = ([y[key] for y in yardsticks] for key in ('alone_s', 'two_at_once_s'))
    yardstick_results = (
        {
            'additions': YARDSTICK_ADDITIONS,
            'tries': YARDSTICK_TRIES,
            'alone_s': statistics.median_low(alone),
            'two_at_once_s': statistics.median_low(two_at_once),
            'alone_s_runs': alone,
            'two_at_once_s_runs': two_at_once,
        }
        if yardsticks
        else None  # every round's failed
    )
    results = {
        'date': datetime.datetime.now().isoformat(timespec='seconds'),
        'machine': {**machine(), 'yardstick': yardstick_results},
        'wall_s': time.monotonic() - wall0,
        'repeats': repeats,
        'paper_game': {k: game[k] for k in ('robots', 'processes', 'sim_s', 'wall_s', 'rtf')},
        'floor': {
            k: floor[k]
            for k in ('robots', 'rtf', 'rtf_runs', 'paper_to_floor', 'paper_to_floor_runs')
        },
        'engine': {k: engine[k] for k in ('robots', 'rtf', 'act_us_p50', 'act_us_p95')},
        'scaling': [
            results_of[(mode, scenario.n_robots, processes)]
            for mode, scenario, processes in configs
            if mode != 'floor' and scenario.n_robots in scaling
        ],
    }
    results['targets'] = target_verdicts(results)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=2) + '\n')
    print(format_speed(results))
    print(f'\n{results["wall_s"]:.0f} s; written to {out}')
    return 0


def spread(values) -> str:
    """' (lowest-highest)' of several runs' values; nothing for one."""
    return f' ({min(values):.2f}-{max(values):.2f})' if len(values) > 1 else ''


def _default_run(results: dict, paper, robots: int, mode: str, processes: int):
    """The scaling run of that configuration if the bench played it as by default (the whole
    paper game at its robot count, SCALING_SIM_S at 100 and 456 robots), else None."""
    sim_s = SCALING_SIM_S.get(robots, paper.duration)
    for run in results['scaling']:
        if (run['robots'], run['mode'], run['processes']) == (robots, mode, processes):
            return run if run['sim_s'] >= sim_s - paper.dt else None
    return None


def _whole_paper_game(results: dict, paper) -> bool:
    game = results['paper_game']
    return game['robots'] == paper.n_robots and game['sim_s'] >= paper.duration - paper.dt


def _value(entry, key: str):
    return None if entry is None else entry[key]


def _default_runs(results: dict, paper) -> list:
    """Every run of the default bench's scaling series (None for those it did not play so)."""
    return [
        _default_run(results, paper, n, mode, processes)
        for n in (paper.n_robots, 100, 456)
        for mode, processes in (('graph', 1), ('graph', 2), ('engine', 1))
    ]


def _largest_bag(results: dict, paper):
    runs = _default_runs(results, paper)
    if None in runs:
        return None  # "at every N"
    return max(r['bag_bytes_per_robot_step'] for r in runs if r['mode'] == 'graph')


#: The speed targets (issue 9): (what is measured, its value in the results of a bench and the
#: default scenario, '>=' or '<=', the bound). A value is None, "not measured", unless the bench
#: played it as the default bench does: the whole paper game; 100 and 456 robots for their
#: SCALING_SIM_S; the whole bench with the default series and --repeats. Not here: an 80 s game
#: of 456 robots through the graph completing (about 6 to 11 minutes by itself).
TARGETS = (
    (
        'paper game, graph, 1 process, recorded: real-time factor',
        lambda r, paper: r['paper_game']['rtf'] if _whole_paper_game(r, paper) else None,
        '>=',
        5.0,
    ),
    (
        "the paper game's rate over the floor's",
        lambda r, paper: r['floor']['paper_to_floor'] if _whole_paper_game(r, paper) else None,
        '>=',
        0.5,
    ),
    (
        'engine act p50 on the paper game, us',
        lambda r, paper: r['engine']['act_us_p50'] if _whole_paper_game(r, paper) else None,
        '<=',
        25.0,
    ),
    (
        'engine act p50 at 456 robots (first 3 s), us',
        lambda r, paper: _value(_default_run(r, paper, 456, 'engine', 1), 'act_us_p50'),
        '<=',
        40.0,
    ),
    (
        'engine real-time factor at 456 robots (first 3 s)',
        lambda r, paper: _value(_default_run(r, paper, 456, 'engine', 1), 'rtf'),
        '>=',
        1.0,
    ),
    (
        '100 robots, graph, 2 processes (first 10 s): real-time factor',
        lambda r, paper: _value(_default_run(r, paper, 100, 'graph', 2), 'rtf'),
        '>=',
        1.0,
    ),
    ('bag bytes per robot-step, largest of the graph runs', _largest_bag, '<=', 250.0),
    (
        'the whole bench, s',
        lambda r, paper: (
            r['wall_s']
            if r['repeats'] == DEFAULT_REPEATS and None not in _default_runs(r, paper)
            else None
        ),
        '<=',
        900.0,
    ),
)


def target_verdicts(results: dict, paper=None) -> list[dict]:
    """[{'target', 'value', 'reached'}] of every TARGETS entry (value and reached None: not
    measured); paper: the default scenario (load_scenario() if None)."""
    paper = load_scenario() if paper is None else paper
    verdicts = []
    for what, value_of, relation, bound in TARGETS:
        value = value_of(results, paper)
        if value is None:
            reached = None
        else:
            reached = value >= bound if relation == '>=' else value <= bound
        verdicts.append(
            {'target': f'{what} {relation} {bound:g}', 'value': value, 'reached': reached}
        )
    return verdicts


def yardstick_sentence(machine: dict) -> str:
    """' The machine's yardstick: ...' (nothing for results without one)."""
    y = machine.get('yardstick')
    if y is None:
        return ''
    return (
        f" The machine's yardstick ({y['additions']:,} additions of pure Python, the fastest of"
        f' {y["tries"]} tries at the start of each round): {y["alone_s"]:.2f} s'
        f'{spread(y["alone_s_runs"])} alone, {y["two_at_once_s"]:.2f} s'
        f'{spread(y["two_at_once_s_runs"])} two at once.'
    )


def format_speed(results: dict) -> str:
    """The results as the README's markdown."""
    game, floor, engine = results['paper_game'], results['floor'], results['engine']
    by_config = {(r['robots'], r['mode'], r['processes']): r for r in results['scaling']}
    game_runs = by_config.get((game['robots'], 'graph', 1), {}).get('rtf_runs', [])
    lines = [
        f'Medians of {results["repeats"]} runs each (lowest-highest in brackets). Paper game '
        f'through the graph, one process, recorded: real-time factor {game["rtf"]:.2f}'
        f'{spread(game_runs)}, {game["sim_s"]:g} s in {game["wall_s"]:.1f} s; the bare graph of '
        f'the same shape (floor): {floor["rtf"]:.2f}{spread(floor["rtf_runs"])}, measured right '
        f'after the game in each round, the game at {floor["paper_to_floor"]:.2f}'
        f'{spread(floor["paper_to_floor_runs"])} of its rate, round by round; the engine: '
        f'{engine["rtf"]:.2f}, act p50 {engine["act_us_p50"]:.1f} us, p95 '
        f'{engine["act_us_p95"]:.1f} us.{yardstick_sentence(results["machine"])}',
        '',
        '| robots | mode | processes | sim s | real-time factor | act p50 us | peak RSS MB '
        '| bag bytes / robot-step |',
        '| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: |',
    ]
    for r in results['scaling']:
        bag = (
            '' if r['bag_bytes_per_robot_step'] is None else f'{r["bag_bytes_per_robot_step"]:.0f}'
        )
        lines.append(
            f'| {r["robots"]} | {r["mode"]} | {r["processes"]} | {r["sim_s"]:g} | {r["rtf"]:.2f}'
            f'{spread(r["rtf_runs"])} | {r["act_us_p50"]:.1f} | {r["peak_rss_mb"]:.0f} | {bag} |'
        )
    if results.get('targets'):  # results written before the targets were judged have none
        lines += ['', '| target | this bench | |', '| --- | ---: | --- |']
    for v in results.get('targets', []):
        value = 'not measured' if v['value'] is None else f'{v["value"]:.2f}'
        verdict = {True: 'reached', False: 'missed', None: ''}[v['reached']]
        lines.append(f'| {v["target"]} | {value} | {verdict} |')
    return '\n'.join(lines)


if __name__ == '__main__':
    sys.exit(main())
