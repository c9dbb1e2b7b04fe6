"""Scenario documents no one planned for: random and mutated ones, to the loader and to
./rlgl run --scenario.

The rule: every document is either refused with a ValueError whose message names what is wrong
(a key of the scenario, or the YAML itself) in one short line, or it is a valid scenario, and
then it is played: a few steps of the in-process engine (core.engine.run_game), every state
finite. Any other exception is a bug of the loader or the validators. ./rlgl run reads and
checks the scenario before ROS starts; that path is run in-process for every document (with
play_game replaced by a stand-in that records the call), and a handful of documents end to end.
"""

import contextlib
import io
import math
import os
import signal
import subprocess
import sys
import tempfile
from dataclasses import fields
from pathlib import Path
from unittest import mock

import numpy as np
import pytest
import references
import yaml
from hypothesis import assume, given
from hypothesis import strategies as st

from rlgl_player.params import MAX_ROBOTS
from rlgl_world.core.engine import run_game
from rlgl_world.core.referee import Referee, Status
from rlgl_world.core.scenario import Scenario
from rlgl_world.core.scenario_file import (
    MAX_TEXT,
    load_scenario,
    scenario_from_dict,
    scenario_from_file,
    scenario_from_text,
    scenario_to_dict,
)

#: A small valid game (3 robots, 16 m field, 2 s) that the mutations start from.
BASE = scenario_to_dict(Scenario(n_robots=3, length=16.0, finish_y=8.0, duration=2.0, seed=4))
KEYS = [f.name for f in fields(Scenario)]
NUMERIC = [f.name for f in fields(Scenario) if f.type in ('int', 'float') and f.name != 'schedule']
PLAYED_STEPS = 3
MAX_MESSAGE = 400  # characters: a message is one line, whatever the document holds


# ------------------------------------------------------------------ what goes into a document
def numbers():
    return st.one_of(
        st.integers(-5, 40),
        st.integers(min_value=-(2**1100), max_value=2**1100),
        st.floats(allow_nan=True, allow_infinity=True),
        st.floats(-100, 100),
        st.sampled_from([0, -0.0, 5e-324, 1e-300, 1e300, 1.7e308, -1e308, 2**53, 2**64, 10**400]),
    )


def scalars():
    return st.one_of(
        st.none(),
        st.booleans(),
        numbers(),
        st.text(max_size=12),
        st.sampled_from(['inf', '.inf', 'nan', '1e3', '1.0e+3', 'paper', 'tanh', 'slot', 'grid']),
    )


def junk():
    """Anything YAML can say: scalars, and lists and mappings of them, nested."""
    return st.recursive(
        scalars(),
        lambda inner: (
            st.lists(inner, max_size=4)
            | st.dictionaries(
                st.one_of(st.text(max_size=8), st.integers(-3, 30)), inner, max_size=4
            )
        ),
        max_leaves=12,
    )


def times():
    return st.lists(
        st.one_of(st.floats(-5, 40).map(lambda x: round(x, 2)), st.just('inf'), numbers()),
        min_size=0,
        max_size=6,
    )


def schedules():
    return st.one_of(
        st.just('paper'),
        st.builds(lambda g, r: {'green': g, 'red': r}, times(), times()),
        # sorted and paired, so that some are valid
        st.lists(st.integers(1, 30), min_size=1, max_size=8, unique=True).map(
            lambda xs: {
                'green': [0.0] + [float(x) for x in sorted(xs)[1::2]],
                'red': [float(x) for x in sorted(xs)[0::2]][: len(sorted(xs)[1::2]) + 1] + ['inf'],
            }
        ),
    )


def start_positions():
    pair = st.lists(
        st.one_of(st.floats(-2, 30).map(lambda x: round(x, 2)), numbers()), min_size=1, max_size=3
    )
    return st.one_of(
        st.lists(pair, max_size=5),
        # near the default layout: jittered, so some overlap and some are valid
        st.lists(
            st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)), min_size=3, max_size=3
        ).map(lambda d: [[1.0 + i * 1.5 + dx, 1.0 + dy] for i, (dx, dy) in enumerate(d)]),
    )


def overrides():
    values = st.dictionaries(
        st.one_of(
            st.sampled_from(['speed_limit', 'accel_limit', 'eta', 'kappa']), st.text(max_size=6)
        ),
        st.one_of(st.floats(0, 3), numbers(), junk()),
        max_size=3,
    )
    return st.dictionaries(st.one_of(st.integers(-1, 5), st.text(max_size=3)), values, max_size=3)


def plausible(key):
    """Values a user might mean for key: near the default, or of the key's own shape."""
    if key == 'schedule':
        return schedules()
    if key == 'start_positions':
        return st.one_of(st.none(), start_positions())
    if key == 'overrides':
        return overrides()
    if key.endswith('_range'):
        return st.lists(st.one_of(st.floats(0, 3), numbers()), min_size=0, max_size=3)
    if isinstance(BASE[key], str):  # a choice: its values and those of the other choices
        return st.sampled_from(
            ['sign', 'tanh', 'slot', 'brake', 'grid', 'staggered', 'paper', 'braking', 'Tanh', '']
        )
    default = BASE[key]
    if isinstance(default, int):
        return st.integers(max(0, default - 3), default + 3)
    return st.floats(0, 3).map(lambda f: round(default * f, 3))


@st.composite
def documents(draw):
    """BASE with one to three keys changed, removed or added: (document, changes)."""
    doc = dict(BASE)
    changes = []
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(['plausible', 'plausible', 'junk', 'remove', 'unknown']))
        if op == 'unknown':
            key = draw(
                st.one_of(st.text(max_size=10), st.sampled_from(['Seed', 'robots', 'n_robot']))
            )
            assume(key not in KEYS)
            doc[key] = draw(junk())
        else:
            key = draw(st.sampled_from(KEYS))
            if op == 'remove':
                doc.pop(key, None)
            else:
                doc[key] = draw(plausible(key) if op == 'plausible' else junk())
        changes.append((op, key))
    return doc, changes


def to_yaml(doc) -> str:
    return yaml.safe_dump(doc, sort_keys=False)


# ------------------------------------------------------------------ the rule
def names_something(message: str) -> bool:
    """A refusal names a key of the scenario (or its parts: robots, positions), or says the
    YAML or the file is at fault."""
    words = KEYS + ['schedule', 'start position', 'robot', 'not valid YAML']
    return any(w in message for w in words) or message.startswith(
        ('scenario: expected a mapping', 'scenario: unknown key(s)')
    )


def check(load):
    """Refused with a short message naming something, or valid and played. The scenario, or
    None if refused."""
    try:
        scenario = load()
    except ValueError as exc:
        message = str(exc)
        assert len(message) <= MAX_MESSAGE, message[:1000]
        assert '\n' not in message.split('not valid YAML')[0], message
        assert names_something(message), message
        return None
    played = run_game(scenario, max_steps=PLAYED_STEPS)
    assert played.n_steps <= PLAYED_STEPS
    assert np.isfinite(played.positions).all() and np.isfinite(played.velocities).all()
    return scenario


@references.examples(300)
@given(documents())
def test_mutated_documents_are_refused_naming_the_key_or_played(case):
    doc, changes = case
    scenario = check(lambda: scenario_from_text(to_yaml(doc)))
    if scenario is not None:
        # what was read is what was written, every number of the right type
        for f in fields(Scenario):
            value = getattr(scenario, f.name)
            if f.type == 'float':
                assert type(value) is float, (f.name, value)
            elif f.type == 'int':
                assert type(value) is int, (f.name, value)


@references.examples(150)
@given(st.sampled_from(NUMERIC), junk())
def test_a_number_of_the_wrong_kind_is_refused_by_its_own_name(key, value):
    """Not a number at all, not finite, or too large to be a float: the message names the key
    itself, not a check further on that stumbled over it."""
    bad_kind = (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or (isinstance(value, float) and not math.isfinite(value))
        or (isinstance(value, int) and abs(value) > 2**1023)
    )
    assume(bad_kind)
    with pytest.raises(ValueError) as exc:
        scenario_from_text(to_yaml({**BASE, key: value}))
    assert str(exc.value).startswith(f'{key} = '), str(exc.value)
    assert len(str(exc.value)) <= MAX_MESSAGE


@st.composite
def edited_texts(draw):
    """A valid document's text with characters deleted, repeated or inserted: broken YAML,
    strings where numbers were, keys run together."""
    text = to_yaml(draw(documents())[0])
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, len(text)))
        j = min(len(text), i + draw(st.integers(0, 12)))
        op = draw(st.sampled_from(['delete', 'repeat', 'insert']))
        if op == 'delete':
            text = text[:i] + text[j:]
        elif op == 'repeat':
            text = text[:j] + text[i:j] + text[j:]
        else:
            text = (
                text[:i]
                + draw(st.text(alphabet=':-[]{}&*!|>#\'"\t\n ,.0e9x\x00', max_size=4))
                + text[i:]
            )
    return text


@references.examples(300)
@given(edited_texts())
def test_edited_texts_are_refused_or_played(text):
    check(lambda: scenario_from_text(text))


@references.examples(100)
@given(st.binary(max_size=300))
def test_random_bytes_in_a_file_are_refused_naming_the_file(data):
    with tempfile.TemporaryDirectory(prefix='rlgl-bad-') as tmp:
        path = Path(tmp) / 'scenario.yaml'
        path.write_bytes(data)
        try:
            scenario_from_file(path)
        except ValueError as exc:
            assert str(exc).startswith(f'scenario file {path}: '), str(exc)
            assert len(str(exc)) <= MAX_MESSAGE + len(str(path)) + 20


def bomb(levels=9):
    """'Billion laughs': each level an alias list of ten of the one before: 10^levels ones."""
    parts = ['&a0 [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]'] + [
        f'&a{i} [' + ', '.join([f'*a{i - 1}'] * 10) + ']' for i in range(1, levels)
    ]
    return '[' + ', '.join(parts) + ']'


@pytest.mark.parametrize(
    'text,words',
    [
        ('n_robots: ' + bomb(), ['n_robots', 'must be a number']),
        ('speed_limit_range: ' + bomb(), ['speed_limit_range', 'must be [low, high]']),
        ('brake_law: ' + bomb(), ['brake_law']),
        ('overrides: {1: {eta: ' + bomb() + '}}', ['overrides[1].eta']),
        ('schedule: ' + bomb(), ['schedule']),
        ('start_positions: ' + bomb(), ['start_positions', 'positions for n_robots']),
        ('n_robots: 2\nstart_positions: [[1, 1], ' + bomb() + ']', ['robot 2', '[x, y]']),
        ('start_positions: &a [*a]', ['start_positions']),
        ('n_robots: &a [*a]', ['n_robots']),
        ('n_robots: ' + '[' * 5000 + ']' * 5000, ['not valid YAML', 'nested']),
        ('n_robots: ' + '9' * 400, ['n_robots', 'too large']),
        ('n_robots: ' + '9' * 5000, ['not valid YAML']),
        ('duration: ' + '9' * 400, ['duration', 'too large']),
        (
            'schedule: {green: [0, ' + '9' * 400 + '], red: [1, inf]}',
            ['schedule.green[2]', 'large'],
        ),
        ('schedule: {green: [0, 1.0e+300], red: [1, inf]}', ['schedule time', '2^53']),
        ('duration: 1.0e+300', ['duration', '2^53']),
        ('n_robots: 100000000000000000000', ['n_robots', f'<= {MAX_ROBOTS}']),
        (f'n_robots: {MAX_ROBOTS + 1}\nwidth: 1.0e+300', ['n_robots', f'<= {MAX_ROBOTS}']),
        ('slot_columns: 100000000\nwidth: 1.0e+300', ['slot_columns']),
        ('dt: 1e-3', ['dt', 'must be a number', 'YAML reads this as text', '1.0e+3']),
        ('start_positions: [["1", "2"]]\nn_robots: 1', ['robot 1', 'x', 'must be a number']),
        ('start_positions: [[true, 1]]\nn_robots: 1', ['robot 1', 'x', 'must be a number']),
        ('brake_law: ' + 'x' * 100_000, ['brake_law', '...']),
        ('x' * (MAX_TEXT + 1), ['longer than any scenario']),
    ],
)
def test_documents_that_would_explode(text, words):
    """Each of these once raised something else than a ValueError (OverflowError,
    RecursionError, MemoryError after minutes), was taken for a number, or made a message of
    hundreds of megabytes (the bomb): each is refused with a short message naming it."""
    with pytest.raises(ValueError) as exc:
        scenario_from_text(text)
    message = str(exc.value)
    assert len(message) <= MAX_MESSAGE, message[:1000]
    for w in words:
        assert w in message, (w, message)


def test_valid_edge_documents_are_played():
    """Values at the edges that are valid: whole numbers for floats (and the reverse), huge
    seeds, an empty document, the schedule by name, wide playgrounds."""
    for text in [
        '',
        'n_robots: 2.0\nwidth: 5\nduration: 1',
        'seed: 100000000000000000000000000\nn_robots: 2',
        'schedule: paper\nn_robots: 1',
        'n_robots: 3\nwidth: 1.0e+6\nstart_spacing: 2.0\nstart_layout: grid',
        'n_robots: 2\nstart_positions: [[1, 1], [3, 1]]\nrunout_margin: -0.0',
    ]:
        scenario = check(lambda text=text: scenario_from_text(text))
        assert scenario is not None, text


def test_files_that_are_not_scenario_files(tmp_path):
    (tmp_path / 'latin1.yaml').write_bytes('n_robots: 3 # \xe9t\xe9\n'.encode('latin-1'))
    fifo = tmp_path / 'fifo.yaml'
    os.mkfifo(fifo)  # reading it would wait for a writer forever
    cases = {
        tmp_path / 'missing.yaml': 'No such file',
        tmp_path: 'Is a directory',
        tmp_path / 'latin1.yaml': 'not UTF-8',
        fifo: 'not a regular file',
        Path('/dev/zero'): 'not a regular file',
        tmp_path / 'latin1.yaml' / 'below_a_file.yaml': 'Not a directory',
    }
    for path, words in cases.items():
        with pytest.raises(ValueError) as exc:
            scenario_from_file(path)
        assert str(exc.value).startswith(f'scenario file {path}: '), str(exc.value)
        assert words in str(exc.value), str(exc.value)
    big = tmp_path / 'big.yaml'
    big.write_text('#' * (MAX_TEXT + 10))
    with pytest.raises(ValueError, match='longer than any scenario'):
        scenario_from_file(big)


# ------------------------------------------------------------------ ./rlgl run --scenario
class Played(Exception):
    """What the stand-in play_game raises: the CLI got as far as starting the game."""


def run_cli(path, *extra):
    """rlgl_world.cli.run.main in-process up to play_game: (exit code, stderr, played scenario)."""
    from rlgl_world.cli import run

    calls = []

    def play_game(scenario, out_dir, *args, **kwargs):
        calls.append(scenario)
        raise Played

    err = io.StringIO()
    with (
        mock.patch.object(run, 'play_game', play_game),
        mock.patch.object(run.StopSignals, 'install', lambda: None),
        mock.patch.object(run, 'ignore_file_size_signal', lambda: None),
        contextlib.redirect_stderr(err),
    ):
        try:
            rc = run.main(['--scenario', str(path), '--out', '/nonexistent/never-written', *extra])
        except Played:
            rc = None
    return rc, err.getvalue(), (calls[0] if calls else None)


@references.examples(60)
@given(st.one_of(documents().map(lambda c: to_yaml(c[0])), edited_texts()))
def test_run_reads_the_scenario_before_ros_and_refuses_it_by_name(text):
    with tempfile.TemporaryDirectory(prefix='rlgl-bad-') as tmp:
        path = Path(tmp) / 'scenario.yaml'
        path.write_text(text, encoding='utf-8')
        try:
            expected = scenario_from_file(path)
        except ValueError as exc:
            expected, reason = None, str(exc)
        rc, stderr, played = run_cli(path)
    if expected is None:
        assert rc == 2 and played is None
        assert stderr == f'rlgl run: {reason}\n'
        assert str(path) in stderr
    else:
        assert rc is None, stderr
        assert played == expected


# ------------------------------------------------------------------ end to end (a handful)
def run_subprocess(*args, timeout=120):
    return subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'run', '--no-progress', *args],
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_run_end_to_end_plays_whole_numbers_where_floats_are_due(tmp_path):
    """`width: 5` once reached the players as an integer ROS parameter: rclpy refused it with a
    traceback ("expecting type 'DOUBLE'"). n_robots: 2.0 the other way round."""
    scenario = tmp_path / 'whole.yaml'
    scenario.write_text(
        'n_robots: 2.0\nwidth: 5\nradius: 0.3\nduration: 1\nlength: 16\nfinish_y: 8\n'
    )
    result = run_subprocess('--scenario', str(scenario), '--out', str(tmp_path / 'bag'))
    assert result.returncode == 0, result.stderr
    assert 'game over at t = 1.00 s: 2 robots' in result.stdout


@pytest.mark.parametrize(
    'name,content,words',
    [
        ('bomb.yaml', ('speed_limit_range: ' + bomb()).encode(), ['speed_limit_range']),
        ('bytes.yaml', bytes(range(256)) * 4, ['not UTF-8']),
        (
            'overlap.yaml',
            b'n_robots: 2\nstart_positions: [[1, 1], [1.2, 1]]\n',
            ['robots 1 and 2', 'overlapping'],
        ),
        (
            'schedule.yaml',
            b'schedule: {green: [0, 8, 4], red: [7, 9, inf]}\n',
            ['schedule.green[3]'],
        ),
    ],
)
def test_run_end_to_end_refuses_before_ros_starts(tmp_path, name, content, words):
    path = tmp_path / name
    path.write_bytes(content)
    result = run_subprocess('--scenario', str(path), '--out', str(tmp_path / 'bag'), timeout=60)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith(f'rlgl run: scenario file {path}: ')
    assert 'Traceback' not in result.stderr and len(result.stderr) < 600
    for w in words:
        assert w in result.stderr, (w, result.stderr)
    assert not (tmp_path / 'bag').exists()


def test_run_end_to_end_refuses_a_directory_as_scenario(tmp_path):
    result = run_subprocess(
        '--scenario', str(tmp_path), '--out', str(tmp_path / 'bag'), timeout=60
    )
    assert result.returncode == 2
    assert result.stderr == f'rlgl run: scenario file {tmp_path}: Is a directory\n'


@pytest.fixture(autouse=True)
def signals_kept():
    """The CLI installs handlers; the tests above patch that, this checks they did."""
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGXFSZ)}
    yield
    assert before == {s: signal.getsignal(s) for s in before}


def test_load_scenario_command_line_overrides_are_checked_too():
    with pytest.raises(ValueError, match='n_robots'):
        load_scenario(robots=0)
    with pytest.raises(ValueError, match='duration'):
        load_scenario(duration=float('nan'))


# A time on its step's time, off it by a float's rounding, or by more than TIME_TOL.
OFF_THE_STEP = st.one_of(st.just(0.0), st.floats(-3e-9, 3e-9), st.floats(-1e-6, 1e-6))


@given(
    steps=st.integers(1, 10**7),
    offset=OFF_THE_STEP,
    dt=st.sampled_from([0.01, 0.005, 0.001, 0.02]),
)
def test_a_duration_is_refused_or_ends_the_engine_and_the_world_on_one_step(steps, offset, dt):
    """The engine plays n_steps; the world ends at the first t = k dt the referee calls over. A
    duration off its step by more than TIME_TOL (80.000000005) once ended them a step apart."""
    duration = steps * dt + offset
    try:
        scenario = scenario_from_dict({'n_robots': 1, 'dt': dt, 'duration': duration})
    except ValueError as exc:
        assert 'duration' in str(exc)
        return
    referee = Referee(scenario.schedule, scenario.finish_y, scenario.speed_tol, duration)
    at_rest, playing = np.zeros((1, 2)), np.array([Status.PLAYING])
    k = scenario.n_steps
    assert referee.game_over(k * dt, at_rest, playing)
    assert not referee.game_over((k - 1) * dt, at_rest, playing)


@given(steps=st.integers(101, 9000), offset=OFF_THE_STEP)
def test_a_schedule_time_is_refused_or_switches_the_light_on_its_step(steps, offset):
    """A red at 7.000000005 was accepted and lit at 7.01."""
    red = steps * 0.01 + offset
    schedule = {'green': [0, 100], 'red': [red, 'inf']}
    try:
        scenario = scenario_from_dict({'n_robots': 1, 'schedule': schedule, 'duration': 120})
    except ValueError as exc:
        assert 'schedule time' in str(exc)
        return
    assert scenario.schedule.phase_at((steps - 1) * 0.01).green
    assert not scenario.schedule.phase_at(steps * 0.01).green


def test_a_duration_of_no_whole_step_is_refused():
    with pytest.raises(ValueError, match=r'duration 1e-10: shorter than one control period'):
        scenario_from_text('duration: 1.0e-10')


@pytest.mark.parametrize(
    'text, key',
    [
        ('seed: 1\nseed: 2', "'seed'"),
        ('overrides: {3: {kappa: 0.1}, 3: {kappa: 0.2}}', '3'),
        ('overrides: {3: {kappa: 0.1, kappa: 0.2}}', "'kappa'"),
    ],
)
def test_a_key_given_twice_is_refused_naming_it(text, key):
    """PyYAML keeps the last of two equal keys without a word."""
    with pytest.raises(ValueError, match=f'found the key {key} twice'):
        scenario_from_text(text)


def test_a_field_is_one_rules_whichever_keys_a_scenario_gives():
    """n_robots 30.0 is 30 robots, on their field; a file that sets the width (the paper's
    scenario, written out) gets the columns of the strips it holds, not more (--scenario
    scenarios/paper.yaml --robots 23 was refused for a slot_columns = 10 that nobody wrote)."""
    assert scenario_from_text('n_robots: 30.0') == scenario_from_text('n_robots: 30')
    paper = Path(__file__).resolve().parents[1] / 'scenarios' / 'paper.yaml'
    for document, field in [
        ({'n_robots': 23}, (10.0, 10)),
        ({'n_robots': 23, 'width': 5.0}, (5.0, 5)),
        ({'n_robots': 40, 'width': 10.0}, (10.0, 10)),
        ({'n_robots': 40, 'width': 12.0}, (12.0, 10)),
        ({'n_robots': 40, 'slot_columns': 10}, (10.0, 10)),
        ({'n_robots': 30, 'slot_columns': 7}, (10.0, 7)),
        ({'n_robots': 3, 'width': 1.0e6}, (1.0e6, 5)),
        ({'n_robots': 23, 'width': 8.0, 'slot_columns': 6}, (8.0, 6)),
    ]:
        scenario = scenario_from_dict(document)
        assert (scenario.width, scenario.slot_columns) == field, document
    scenario = load_scenario(paper, robots=23)
    assert (scenario.n_robots, scenario.width, scenario.slot_columns) == (23, 5.0, 5)
