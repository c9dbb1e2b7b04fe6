"""The paper's figures drawn from a recorded game: every file, its size, that it is not blank,
and that a snapshot's finish line has the colour of the light in force."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from rlgl_world.core.summary import robot_barriers
from rlgl_world.offline import figures
from rlgl_world.offline.recording import load

SHORT = Path(__file__).parent / 'data' / 'short_game.yaml'
PNGS = [
    'snapshot_t00',
    'snapshot_t23',
    'snapshot_t47',
    'snapshot_t80',
    'snapshots',
    'vy_live',
    'vy_dead',
    'h1',
    'h2',
    'h3',
    'h4',
]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """The short game cut to 10 s (robot 7 is out at 7 s), through the node graph."""
    root = tmp_path_factory.mktemp('figures')
    scenario = yaml.safe_load(SHORT.read_text())
    scenario['duration'] = 10.0
    path = root / 'scenario.yaml'
    path.write_text(yaml.safe_dump(scenario))
    out = root / 'bag'
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'rlgl_world.cli',
            'run',
            '--no-progress',
            '--scenario',
            str(path),
            '--out',
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, f'launcher failed:\n{result.stdout}\n{result.stderr}'
    return out


@pytest.fixture(scope='module')
def rec(bag):
    return load(bag)


@pytest.fixture(scope='module')
def drawn(bag, tmp_path_factory):
    """./rlgl analyze BAG --figures DIR, as a user runs it."""
    out = tmp_path_factory.mktemp('figs')
    result = subprocess.run(
        [sys.executable, '-m', 'rlgl_world.cli', 'analyze', str(bag), '--figures', str(out)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return out, result.stdout


def test_a_figures_folder_that_cannot_be_written_is_refused_before_the_bag_is_read(tmp_path):
    """Once FileExistsError's traceback, after the whole bag was read."""
    taken = tmp_path / 'a_file'
    taken.write_text('kept')
    result = subprocess.run(
        [*(sys.executable, '-m', 'rlgl_world.cli', 'analyze'), str(tmp_path / 'no_bag')]
        + ['--figures', str(taken)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2 and 'Traceback' not in result.stderr
    assert f'--figures {taken}: not a directory that can be written' in result.stderr
    assert taken.read_text() == 'kept'


def pixels(path):
    return np.asarray(Image.open(path).convert('RGB')).astype(int)


def near(img, hex_color, tol=12):
    rgb = np.array([int(hex_color[k : k + 2], 16) for k in (1, 3, 5)])
    return int((np.abs(img - rgb).max(axis=-1) <= tol).sum())


def test_every_figure_is_written_and_not_blank(drawn):
    out, stdout = drawn
    for name in PNGS:
        path = out / f'{name}.png'
        assert path.exists(), name
        img = Image.open(path)
        w, h = img.size
        assert w == pytest.approx(figures.WIDTH_IN * figures.DPI, abs=2), (
            name
        )  # one journal column at 300 dpi
        assert 200 < h < 3000, name
        px = pixels(path)
        assert px.std() > 20, f'{name} looks blank'
        assert (px.sum(axis=-1) < 300).mean() > 0.002, f'{name}: hardly anything drawn'
    assert (out / 'game.gif').exists()
    assert 'figures (12)' in stdout


def test_animation_covers_the_game_and_stays_small(drawn, rec):
    gif = drawn[0] / 'game.gif'
    assert gif.stat().st_size < 3_000_000
    img = Image.open(gif)
    # one frame every 0.5 s from 0 to the end (10 s) -> 21 frames
    assert img.n_frames == int(round(rec.t[-1] / 0.5)) + 1
    img.seek(0)
    first = np.asarray(img.convert('RGB')).astype(int)
    img.seek(img.n_frames - 1)
    last = np.asarray(img.convert('RGB')).astype(int)
    assert first.std() > 10 and np.abs(first - last).sum() > 0, 'the robots do not move'


def test_snapshot_finish_line_has_the_light_colour(rec, tmp_path):
    """Green at 0 s and 10 s (the game's last state, green phase 2), red at 7.5 s (red of phase "
    "1)."""
    for t, green in ((0.0, True), (7.5, False), (10.0, True)):
        assert figures.light_is_green(rec, t) is green
        path = figures.fig_snapshot(rec, t, tmp_path / f's{t}.png')
        img = pixels(path)
        n_green, n_red = near(img, figures.GREEN), near(img, figures.RED)
        if green:
            assert n_green > 500 and n_red < 50, (t, n_green, n_red)
        else:
            assert n_red > 500 and n_green < 50, (t, n_green, n_red)
    # the recorded light agrees with the schedule at those times
    from rlgl_world.offline.recording import light_at

    assert light_at(rec, 0.0)['state'] == 1 and light_at(rec, 7.5)['state'] == 2


def test_snapshot_after_the_end_shows_the_last_state(rec, drawn):
    s, ended = figures.snapshot_index(rec, 23.0)
    assert ended and s == len(rec.t) - 1
    s, ended = figures.snapshot_index(rec, 7.0)
    assert not ended and rec.t[s] == pytest.approx(7.0)
    # the field of t = 7 s: robot 7 (out at 7.00 s) is a gray square from then on, 7 circles in
    # play
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    line, artists = figures.draw_field(ax, rec, s)
    kinds = [type(a).__name__ for a in artists]
    assert kinds.count('Rectangle') == 1 and kinds[list(rec.ids).index(7)] == 'Rectangle'
    assert kinds.count('Circle') == 7
    plt.close(fig)
    # the dead robot's square is gray in the PNG of the last state, which shows no red
    img = pixels(drawn[0] / 'snapshot_t23.png')
    assert near(img, figures.DEAD, tol=3) > 30
    assert near(img, figures.RED) < 50


def test_h_figures_from_the_barriers(rec, tmp_path):
    b = robot_barriers(rec)
    for name, draw in (('h2', figures.fig_h2), ('h4', figures.fig_h4)):
        px = pixels(draw(rec, b, tmp_path / f'{name}.png'))
        assert px.std() > 20
    # h4 exists only after robot 7's elimination at 7 s
    h4 = b[..., 5]
    assert (
        not np.isfinite(h4[rec.t < 7.0 - 1e-9]).any()
        and np.isfinite(h4[rec.t >= 7.0 - 1e-9]).any()
    )
