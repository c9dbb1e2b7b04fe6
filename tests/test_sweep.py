"""./rlgl sweep (core/sweep.py, cli/sweep.py): seeded games of both barrier families in parallel,
one record per game, one table (or JSON object) per family with the keys the issue names."""

import json
import os
import signal
import subprocess
import sys
import time

import pytest
from process_tree import alive, descendants

from rlgl_world.cli.sweep import main
from rlgl_world.core import sweep

#: the keys `./rlgl sweep --json` promises for each family
PROMISED = (
    'barrier',
    'games',
    'collision_games',
    'exit_games',
    'negative_h_games',
    'velocity_violation_games',
    'infeasible_qps',
    'relaxed_qps',
    'eliminated',
    'finished',
    'mean_finish_time',
)


def record(barrier, seed, **change):
    base = {
        'barrier': barrier,
        'seed': seed,
        'robots': 3,
        'collision': False,
        'exit': False,
        'negative_h': False,
        'velocity_violation': False,
        'infeasible_qps': 0,
        'relaxed_qps': 0,
        'eliminated': 0,
        'finished': 0,
        'finish_times': [],
        'min_distance': 1.0,
        'min_h': {},
        'cpu_s': 1.0,
    }
    return {**base, **change}


def test_table_counts_games_and_sums_outcomes_per_family():
    records = [
        record('paper', 0, collision=True, infeasible_qps=5, eliminated=1, min_distance=0.4),
        record(
            'paper',
            1,
            collision=True,
            exit=True,
            negative_h=True,
            relaxed_qps=2,
            finished=2,
            finish_times=[40.0, 50.0],
            cpu_s=3.0,
        ),  # fmt: skip
        record('braking', 0, finished=1, finish_times=[60.0], min_distance=0.65),
    ]
    paper = sweep.table(records, 'paper')
    assert tuple(paper)[: len(PROMISED)] == PROMISED == sweep.TABLE_KEYS[: len(PROMISED)]
    assert paper == {
        'barrier': 'paper',
        'games': 2,
        'collision_games': 2,
        'exit_games': 1,
        'negative_h_games': 1,
        'velocity_violation_games': 0,
        'infeasible_qps': 5,
        'relaxed_qps': 2,
        'eliminated': 1,
        'finished': 2,
        'mean_finish_time': 45.0,
        'min_distance': 0.4,
        'cpu_s_per_game': 2.0,
    }
    braking = sweep.table(records, 'braking')
    assert (braking['games'], braking['collision_games'], braking['mean_finish_time']) == (
        1,
        0,
        60.0,
    )
    text = sweep.format_table(braking, [0])
    assert text.startswith('barrier: braking (1 games, seeds 0-0)') and '60.0' in text
    with pytest.raises(ValueError, match="barrier = 'ecbf'"):
        sweep.table(records, 'ecbf')


@pytest.fixture(scope='module')
def short_scenario(tmp_path_factory):
    path = tmp_path_factory.mktemp('sweep') / 'short.yaml'
    path.write_text('duration: 8.0\n')
    return str(path)


def test_sweep_plays_both_families_over_processes_and_prints_one_json_per_family(
    short_scenario, tmp_path, capsys
):
    """Two seeds of each family, two processes: one JSON object per family, and each game's record
    is the one the same game played alone gives (cpu_s aside)."""
    out = tmp_path / 'games.jsonl'
    argv = ['--seeds', '2', '--robots', '3', '--scenario', short_scenario, '--processes', '2']
    assert main([*argv, '--json', '--no-progress', '--out', str(out)]) == 0
    tables = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [t['barrier'] for t in tables] == ['paper', 'braking']
    for t in tables:
        assert tuple(t) == sweep.TABLE_KEYS and t['games'] == 2
    records = [json.loads(line) for line in out.read_text().splitlines()]
    assert sorted((r['barrier'], r['seed']) for r in records) == [
        ('braking', 0), ('braking', 1), ('paper', 0), ('paper', 1)
    ]  # fmt: skip
    alone = sweep.play('braking', 1, 3, short_scenario)
    mine = next(r for r in records if (r['barrier'], r['seed']) == ('braking', 1))
    assert {**mine, 'cpu_s': 0} == {**alone, 'cpu_s': 0}
    assert [sweep.table(records, t['barrier']) for t in tables] == [
        {**t, 'cpu_s_per_game': sweep.table(records, t['barrier'])['cpu_s_per_game']}
        for t in tables
    ]
    # the tables as text, one family
    assert main([*argv[:2], '--robots', '3', '--scenario', short_scenario, '--barrier', 'braking',
                 '--no-progress']) == 0  # fmt: skip
    text = capsys.readouterr().out
    assert text.startswith('barrier: braking (2 games, seeds 0-1)') and 'paper' not in text


@pytest.mark.parametrize(
    'argv, words',
    [
        (['--seeds', '0'], ['--seeds 0']),
        (['--seeds', '1', '--processes', '0'], ['--processes 0']),
        (['--seeds', '1', '--robots', '0'], ['n_robots = 0']),
    ],
)
def test_bad_input_is_refused_by_name_before_any_game(argv, words, capsys):
    assert main([*argv, '--no-progress']) == 2
    err = capsys.readouterr().err
    assert all(w in err for w in words), err


def test_an_existing_out_file_is_never_overwritten(tmp_path, capsys):
    out = tmp_path / 'games.jsonl'
    out.write_text('kept\n')
    assert main(['--seeds', '1', '--out', str(out), '--no-progress']) == 2
    assert 'exists already' in capsys.readouterr().err and out.read_text() == 'kept\n'


def test_an_out_file_that_cannot_be_made_is_refused_by_name_before_any_game(tmp_path, capsys):
    out = tmp_path / 'no_such_folder' / 'games.jsonl'  # once: FileNotFoundError's traceback
    assert main(['--seeds', '1', '--out', str(out), '--no-progress']) == 2
    err = capsys.readouterr().err
    assert f'--out {out}: cannot be written (No such file or directory)' in err


@pytest.mark.parametrize(
    'signum, whole_group, returncode',
    [(signal.SIGTERM, False, 143), (signal.SIGINT, True, 130)],
    ids=['SIGTERM to the sweep', 'Ctrl-C'],
)
def test_a_stopped_sweep_keeps_its_records_and_leaves_no_worker(
    short_scenario, tmp_path, signum, whole_group, returncode
):
    """A sweep stopped half-way (SIGTERM to its own process, or Ctrl-C, which reaches the whole
    process group): it says how far it got, every record written so far is whole, no traceback
    is printed and no worker plays on."""
    out = tmp_path / 'games.jsonl'
    process = subprocess.Popen(
        [sys.executable, '-m', 'rlgl_world.cli', 'sweep', '--seeds', '200', '--robots', '3']
        + ['--scenario', short_scenario, '--processes', '2', '--no-progress', '--out', str(out)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # a process group of its own, as a shell's job
    )
    deadline = time.monotonic() + 120
    while not (out.exists() and out.read_text().count('\n') >= 2):
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, 'no game ended'
        time.sleep(0.1)
    workers = descendants(process.pid)
    assert len(workers) == 2
    if whole_group:
        os.killpg(process.pid, signum)
    else:
        process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == returncode, stderr
    lines = out.read_text().splitlines()
    assert (
        f'interrupted by {signal.Signals(signum).name} after {len(lines)} of 400 games' in stderr
    )
    assert 'Traceback' not in stderr, stderr
    assert all(json.loads(line)['barrier'] in ('paper', 'braking') for line in lines)
    deadline = time.monotonic() + 30
    while left := {pid for pid in workers if alive(pid)}:
        assert time.monotonic() < deadline, f'workers still running: {left}'
        time.sleep(0.1)
