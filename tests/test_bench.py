"""./rlgl bench still runs end to end and writes its results (a tiny game; no timing is "
"asserted)."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import pytest
from process_tree import alive, command_line, descendants


def test_bench_writes_every_run_with_its_measurements(tmp_path):
    out = tmp_path / 'results.json'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'bench',
            '--robots',
            '2',
            '--duration',
            '1',
            '--scaling',
            '2,3',
            '--scaling-duration',
            '0.5',
            '--repeats',
            '1',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert result.returncode == 0, result.stderr
    results = json.loads(out.read_text())
    assert results['paper_game'].keys() == {'robots', 'processes', 'sim_s', 'wall_s', 'rtf'}
    assert results['paper_game']['sim_s'] == 1.0 and results['paper_game']['rtf'] > 0
    assert results['floor']['robots'] == 2 and results['floor']['rtf'] > 0
    assert results['repeats'] == 1 and len(results['floor']['rtf_runs']) == 1
    assert results['floor']['paper_to_floor'] == (
        results['paper_game']['rtf'] / results['floor']['rtf']
    )
    assert results['engine'].keys() == {'robots', 'rtf', 'act_us_p50', 'act_us_p95'}
    assert 0 < results['engine']['act_us_p50'] <= results['engine']['act_us_p95']
    runs = {(r['robots'], r['mode'], r['processes']): r for r in results['scaling']}
    assert sorted(runs) == [
        (n, m, p) for n in (2, 3) for m, p in (('engine', 1), ('graph', 1), ('graph', 2))
    ]
    for (robots, mode, _), r in runs.items():
        assert r['sim_s'] == (1.0 if robots == 2 else 0.5)
        assert r['rtf'] > 0 and r['act_us_p50'] > 0 and r['peak_rss_mb'] > 0
        # a robot-step of 2 or 3 robots: the state's share and a command, tens to hundreds of bytes
        assert (r['bag_bytes_per_robot_step'] is None) == (mode == 'engine')
        assert mode == 'engine' or 50 < r['bag_bytes_per_robot_step'] < 5000
    yardstick = results['machine']['yardstick']
    assert yardstick['alone_s_runs'] == [yardstick['alone_s']] and yardstick['alone_s'] > 0
    assert yardstick['two_at_once_s'] > 0
    assert '| robots | mode |' in result.stdout and "The machine's yardstick" in result.stdout
    # 2 robots for 1 s is not the default bench: no target is judged on it
    assert len(results['targets']) == 8 and '| target | this bench | |' in result.stdout
    assert all(v['value'] is None and v['reached'] is None for v in results['targets'])


def default_bench_results(**changes):
    """Results of a default bench, made up: every run of the series, the whole paper game."""
    from rlgl_world.core.scenario_file import load_scenario

    paper = load_scenario()
    runs = [
        dict(robots=n, mode=mode, processes=p, sim_s=sim_s, rtf=1.5, act_us_p50=20.0)
        | dict(bag_bytes_per_robot_step=None if mode == 'engine' else 90.0)
        for n, sim_s in ((paper.n_robots, paper.duration), (100, 10.0), (456, 3.0))
        for mode, p in (('graph', 1), ('graph', 2), ('engine', 1))
    ]
    results = {
        'repeats': 3,
        'wall_s': 800.0,
        'paper_game': dict(robots=paper.n_robots, sim_s=paper.duration, rtf=5.0),
        'floor': dict(paper_to_floor=0.49),
        'engine': dict(act_us_p50=25.0),
        'scaling': runs,
    }
    results.update(changes)
    return results


def test_each_target_is_reached_or_missed_on_a_default_bench():
    from rlgl_world.cli import bench

    results = default_bench_results()
    results['scaling'][-1]['act_us_p50'] = 40.5  # 456 robots, engine
    results['scaling'][3]['bag_bytes_per_robot_step'] = 251.0  # 100 robots, graph, 1 process
    verdicts = bench.target_verdicts(results)
    assert [v['reached'] for v in verdicts] == [True, False, True, False, True, True, False, True]
    assert verdicts[0]['target'] == (
        'paper game, graph, 1 process, recorded: real-time factor >= 5'
    )
    assert [v['value'] for v in verdicts] == [5.0, 0.49, 25.0, 40.5, 1.5, 1.5, 251.0, 800.0]


def test_a_target_the_bench_did_not_play_as_by_default_is_not_measured():
    from rlgl_world.cli import bench

    short = default_bench_results()
    short['paper_game']['sim_s'] = 40.0  # --duration 40
    short['scaling'][-1]['sim_s'] = 1.0  # --scaling-duration 1 (456 robots, engine)
    verdicts = bench.target_verdicts(short)
    not_measured = [v['target'] for v in verdicts if v['value'] is None]
    assert [v['reached'] for v in verdicts] == [None, None, None, None, None, True, None, None]
    assert len(not_measured) == 7  # the bags and the whole bench need every default run
    fewer = bench.target_verdicts(default_bench_results(repeats=1))
    assert fewer[-1]['value'] is None and fewer[0]['reached'] is True
    table = bench.format_speed(
        {
            'repeats': 1,
            'machine': {},
            'paper_game': dict(robots=2, rtf=5.0, sim_s=1.0, wall_s=0.2),
            'floor': dict(rtf=10.0, rtf_runs=[10.0], paper_to_floor=0.5, paper_to_floor_runs=[]),
            'engine': dict(rtf=20.0, act_us_p50=25.0, act_us_p95=30.0),
            'scaling': [],
            'targets': verdicts,
        }
    )
    assert '| engine real-time factor at 456 robots (first 3 s) >= 1 | not measured |  |' in table
    assert (
        '| 100 robots, graph, 2 processes (first 10 s): real-time factor >= 1 | 1.50 | reached |'
        in table
    )


def test_the_yardstick_loops_of_two_interpreters_run_at_once():
    from rlgl_world.cli import bench

    spans = bench.yardstick_spans(2)
    assert len(spans) == 2 and all(start < end for start, end in spans)
    assert max(start for start, _ in spans) < min(end for _, end in spans)


@pytest.mark.parametrize(
    'loop, message',
    [
        ('raise SystemExit(3)', "exited with code 3 (said '')"),
        ('import time; time.sleep(30)', "did not start (said '')"),
        ("print('ready', flush=True); import os; os.kill(os.getpid(), 9)", 'killed by SIGKILL'),
        ("print('ready', flush=True); input(); print('fast')", "printed 'fast\\n', not its times"),
        ("print('ready', flush=True); import time; time.sleep(30)", 'did not end in 1 s'),
    ],
)
def test_a_yardstick_loop_that_fails_is_an_error_saying_how(monkeypatch, loop, message):
    from rlgl_world.cli import bench

    monkeypatch.setattr(bench, '_YARDSTICK', loop)
    with pytest.raises(RuntimeError, match=re.escape(message)):
        bench.yardstick_spans(2, timeout=1.0)


def test_bench_rounds_pair_each_game_with_the_floor_run_after_it(tmp_path, monkeypatch, capsys):
    """Every configuration once a round, the floor right after the paper game; each reported by
    its lower-median run, the game's rate over the floor's kept round by round. The runs are
    made up here (their rate says which call made them), so the test sees the order. Each round
    starts with the machine's yardstick; a round whose yardstick fails goes on without it."""
    from rlgl_world.cli import bench
    from rlgl_world.core.scenario_file import load_scenario

    calls, order = [], []

    def fake_measure(mode, scenario, processes=1):
        calls.append((mode, scenario.n_robots, processes))
        order.append(calls[-1])
        rtf = {'graph': 5.0, 'floor': 10.0, 'engine': 2.0}[mode] + len(calls) % 4
        return {
            **dict(robots=scenario.n_robots, processes=processes, mode=mode, rtf=rtf),
            **dict(sim_s=1.0, wall_s=1.0 / rtf, act_us_p50=1.0, act_us_p95=2.0),
            **dict(peak_rss_mb=1.0, bag_bytes_per_robot_step=None),
        }

    monkeypatch.setattr(bench, 'measure_apart', fake_measure)
    yardsticks = iter([(0.3, 0.4), None, (0.4, 0.3), (0.1, 0.6)])

    def fake_yardstick():
        order.append('yardstick')
        values = next(yardsticks)
        if values is None:
            raise RuntimeError('the yardstick loop exited with code 1')
        return dict(zip(('alone_s', 'two_at_once_s'), values))

    monkeypatch.setattr(bench, 'yardstick', fake_yardstick)
    out = tmp_path / 'results.json'
    paper = load_scenario(robots=2, duration=1.0)
    assert bench.speed(paper, [2, 3], 0.5, 4, out) == 0
    one_round = [
        ('graph', 2, 1), ('floor', 2, 1), ('graph', 2, 2), ('engine', 2, 1),
        ('graph', 3, 1), ('graph', 3, 2), ('engine', 3, 1),
    ]  # fmt: skip
    assert order == (['yardstick'] + one_round) * 4
    assert (
        'round 2: no yardstick (the yardstick loop exited with code 1)' in capsys.readouterr().out
    )
    results = json.loads(out.read_text())
    game_runs = [5.0 + (1 + 7 * r) % 4 for r in range(4)]  # calls 1, 8, 15, 22
    floor_runs = [10.0 + (2 + 7 * r) % 4 for r in range(4)]  # calls 2, 9, 16, 23
    assert results['floor']['rtf_runs'] == floor_runs
    ratios = [g / f for g, f in zip(game_runs, floor_runs, strict=True)]
    assert results['floor']['paper_to_floor_runs'] == ratios
    assert results['floor']['paper_to_floor'] == sorted(ratios)[1]  # the lower median of 4
    assert results['paper_game']['rtf'] == sorted(game_runs)[1]
    by_config = {(r['robots'], r['mode'], r['processes']): r for r in results['scaling']}
    assert by_config[(2, 'graph', 1)]['rtf_runs'] == game_runs
    yardstick = results['machine']['yardstick']  # the rounds that had one
    assert yardstick['alone_s_runs'] == [0.3, 0.4, 0.1] and yardstick['alone_s'] == 0.3
    assert yardstick['two_at_once_s_runs'] == [0.4, 0.3, 0.6]
    assert yardstick['two_at_once_s'] == 0.4


def test_a_sigterm_to_the_bench_alone_ends_the_game_it_measures(tmp_path):
    """SIGTERM to the bench's own process only (a job scheduler's stop, not Ctrl-C, which
    reaches the whole process group): the run under way, in its own process, ends too, with its
    bag writer and its temporary folder, and no results file is written from a bench cut
    short."""
    out, temporary = tmp_path / 'results.json', tmp_path / 'tmp'
    temporary.mkdir()
    process = subprocess.Popen(
        [sys.executable, '-m', 'rlgl_world.cli', 'bench', '--robots', '4', '--duration', '600']
        + ['--scaling', '4', '--repeats', '1', '--out', str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, 'TMPDIR': str(temporary)},
    )
    deadline = time.monotonic() + 120
    while not any(
        b'rlgl_world.offline.bag_file' in command_line(pid) for pid in descendants(process.pid)
    ):
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, 'the graph game did not start'
        time.sleep(0.2)
    below = descendants(process.pid)
    process.send_signal(signal.SIGTERM)
    process.wait(timeout=30)
    deadline = time.monotonic() + 60
    while left := {pid for pid in below if alive(pid)}:
        assert time.monotonic() < deadline, f'still running after the bench ended: {left}'
        time.sleep(0.2)
    assert not out.exists()
    assert not list(temporary.glob('rlgl-bench-*')), 'the run left its temporary folder'


@pytest.mark.parametrize(
    'args, message',
    [
        (['--repeats', '0'], '--repeats 0: must be >= 1'),
        # each once passed the checks and raised in the middle of the bench
        (['--scaling-duration', '0.015'], '--scaling-duration 0.015: dt = 0.01: does not divide'),
        (['--scaling-duration', 'nan'], 'argument --scaling-duration: nan: must be'),
    ],
)
def test_bench_refuses_bad_arguments_naming_them(tmp_path, args, message):
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'bench', *args, '--out', str(tmp_path / 'r')],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert message in result.stderr
    assert 'Traceback' not in result.stderr and not (tmp_path / 'r').exists()


def test_bench_refuses_a_bad_robot_count(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'bench',
            '--robots',
            '0',
            '--out',
            str(tmp_path / 'r.json'),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert 'n_robots' in result.stderr


def test_soak_measures_every_game_and_no_game_leaves_anything_behind(tmp_path):
    """./rlgl bench --soak in miniature: two games of each kind. What a graph game made (its
    rclpy context, nodes, executor, DDS participant threads and sockets) is gone once the next
    one ends: growth after the warm-up game is within the bounds, which for descriptors,
    threads and rclpy objects are zero. No timing is asserted."""
    out = tmp_path / 'soak.json'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'bench',
            '--soak',
            '--engine-games',
            '2',
            '--graph-games',
            '2',
            '--robots',
            '2',
            '--duration',
            '1',
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    soak = json.loads(out.read_text())
    assert soak['games'] == {'engine': 2, 'graph': 2} and soak['within_bounds'] is True
    assert [len(soak['samples'][kind]) for kind in ('engine', 'graph')] == [2, 2]
    for kind in ('engine', 'graph'):
        assert set(soak['growth_after_warm_up'][kind]) == set(soak['bounds'][kind]) | {
            'within_bounds'
        }
    assert all(s['ros_objects'] == 0 for s in soak['samples']['graph'])
    assert soak['samples']['graph'][0]['threads'] > soak['samples']['start']['threads']


def test_soak_refuses_a_negative_game_count(tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'bench', '--soak', '--graph-games', '-1'],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and '--graph-games' in result.stderr


PEAK_OF_ONE_CHILD = """
import subprocess, sys
from pathlib import Path
from rlgl_world.cli.bench import PeakMemory, _vm_hwm_kb

ballast = b'x' * (300 << 20)  # this process large, as a launcher is
own = _vm_hwm_kb(Path('/proc/self/status'))
memory = PeakMemory(period=0.1)
child = subprocess.Popen(
    [sys.executable, '-c', "import time; b = b'y' * (200 << 20); time.sleep(1.0)"]
)
child.wait(timeout=60)
print(own, memory.stop_kb())
"""


def test_peak_memory_counts_each_child_by_its_own_high_water_mark():
    """A child that touches 200 MB and ends adds about 200 MB, not the size of its parent (which
    getrusage's RUSAGE_CHILDREN would report for a child forked from a large process). In a
    process of its own, whose one child is that one: PeakMemory counts every child, and this
    test process has others (the underlay tests' set-ups, in the background)."""
    result = subprocess.run(
        [sys.executable, '-c', PEAK_OF_ONE_CHILD], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr
    own, total = map(int, result.stdout.split())
    assert 200 << 10 <= total - own <= 260 << 10, (own, total)


def test_the_floor_decodes_each_state_once_per_process_as_a_game_does(monkeypatch):
    """The floor is a game's graph without its work: its players, like a game's (parse_state),
    share one decode of each state, or the floor would be slowed by decodes no game makes."""
    from rlgl_doll import cdr
    from rlgl_world.ros.floor import floor_steps_per_second

    decoded = {'WorldState': 0, 'Command': 0}
    decode = cdr.Codec.decode

    def counted(self, data, skip=frozenset()):
        decoded[self.type_name] += 1
        return decode(self, data, skip)

    monkeypatch.setattr(cdr.Codec, 'decode', counted)
    n = 4
    assert floor_steps_per_second(n, seconds=0.5) > 0
    steps = decoded['Command'] / n  # the world decodes each player's answer to each step
    assert steps > 10
    assert decoded['WorldState'] <= steps + 1, decoded
