"""Compiled kernels never outlive the sources they were compiled from (rlgl_player.kernel_cache):
numba checks a cached kernel against its own file only, so an edit of a module whose functions or
constants another module's kernel compiled in went unseen."""

import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

import rlgl_doll
import rlgl_player
import rlgl_world
from rlgl_player import braking
from rlgl_player.kernel_cache import KEEP, kernel_cache_dir, prune_kernel_caches

# The pair's barrier in the braking family, by the summary's compiled pass: pair_minima
# (summary.py) compiles braking.pair_barrier and braking.BETA (braking.py) into its own cache.
PAIR_H2 = """
import numba
import numpy as np
from rlgl_player import braking
from rlgl_world.core.summary import H2, pair_minima

one = np.ones((1, 2), bool)
lowest = pair_minima(
    True, np.array([1, 2]), np.array([[0.0, 1.0]]), np.zeros((1, 2)), np.array([[0.5, -0.5]]),
    np.zeros((1, 2)), np.array([0.3, 0.3]), one, ~one, 0.4, 0.65, 0.3, 0.8, braking.DIRECTIONS,
)[0]
print(repr(float(lowest[H2, 0])), numba.config.CACHE_DIR)
"""


# Where this process's kernels would be cached, and whether it can be written.
WHERE_KERNELS_GO = """
import os
import numba
import {package}
print(numba.config.CACHE_DIR, os.access(numba.config.CACHE_DIR, os.W_OK))
"""


def pair_h2(beta: float) -> float:
    """What PAIR_H2 must print with braking.BETA = beta."""
    return braking.pair_barrier(
        0.0, 0.0, 0.5, 0.0, 0.3, 1.0, 0.0, -0.5, 0.0, 0.3, 0.65, 0.8, beta, braking.DIRECTIONS
    )[0]


@pytest.fixture
def packages(tmp_path):
    """A copy of rlgl_doll, rlgl_player and rlgl_world, without their caches."""
    root = tmp_path / 'packages'
    for package in (rlgl_doll, rlgl_player, rlgl_world):
        source = Path(package.__file__).parent
        shutil.copytree(source, root / source.name, ignore=shutil.ignore_patterns('__pycache__'))
    return root


def pair_h2_of(packages: Path, kernels: Path):
    """(what PAIR_H2 prints, numba's cache directory, stderr) with these packages and
    RLGL_KERNEL_CACHE = kernels."""
    env = {
        **os.environ,
        'PYTHONPATH': os.pathsep.join([str(packages), os.environ.get('PYTHONPATH', '')]),
        'RLGL_KERNEL_CACHE': str(kernels),
    }
    done = subprocess.run(
        [sys.executable, '-c', PAIR_H2], env=env, capture_output=True, text=True, check=True
    )
    value, cache = done.stdout.split()
    return float(value), Path(cache), done.stderr


def test_an_edit_of_a_module_another_kernel_compiled_in_is_compiled_anew(packages, tmp_path):
    kernels = tmp_path / 'kernels'
    before, first, _ = pair_h2_of(packages, kernels)
    assert before == pair_h2(braking.BETA)
    assert first.parent == kernels and list(first.rglob('*.nbi')), 'nothing cached where asked'
    module = packages / 'rlgl_player' / 'braking.py'
    text = module.read_text()
    assert '\nBETA = 0.9\n' in text
    module.write_text(text.replace('\nBETA = 0.9\n', '\nBETA = 0.5\n'))
    assert pair_h2(0.5) != pair_h2(0.9)
    after, second, _ = pair_h2_of(packages, kernels)
    assert after == pair_h2(0.5)  # not the kernel compiled with BETA = 0.9
    assert second.parent == kernels and second != first
    assert not list(packages.rglob('*.nbi')), 'kernels cached beside the sources'


def test_a_cache_that_cannot_be_written_is_not_traded_for_one_beside_the_sources(tmp_path):
    """numba itself would fall back to __pycache__, where an edit elsewhere goes unseen: the
    process gets a writable directory of its own, and says so."""
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    env = {**os.environ, 'RLGL_KERNEL_CACHE': str(blocker / 'kernels')}
    done = subprocess.run(
        [sys.executable, '-c', WHERE_KERNELS_GO.format(package='rlgl_world')],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    )
    cache, writable = done.stdout.split()
    assert 'cannot be written' in done.stderr and str(blocker / 'kernels') in done.stderr
    assert Path(cache).name.startswith('rlgl-kernels-') and writable == 'True'
    assert not Path(cache).exists()  # removed at exit


def test_a_player_alone_and_the_world_share_one_cache_directory():
    """The world's core compiles in the player's functions: one digest covers both, whichever
    package a process imports."""
    where = [
        subprocess.run(
            [sys.executable, '-c', WHERE_KERNELS_GO.format(package=package)],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.split()[0]
        for package in ('rlgl_player', 'rlgl_world')
    ]
    assert where[0] == where[1]
    assert Path(where[0]) == kernel_cache_dir(rlgl_player.KERNEL_SOURCES)
    assert any(root.name == 'core' for root in rlgl_player.KERNEL_SOURCES)


def test_the_cache_directory_follows_every_source_and_only_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv('RLGL_KERNEL_CACHE', str(tmp_path / 'kernels'))
    a, b = tmp_path / 'a', tmp_path / 'b'
    for root in (a, b / 'sub'):
        root.mkdir(parents=True)
        (root / 'kernels.py').write_text('X = 1\n')
    (a / 'notes.txt').write_text('not a source')
    first = kernel_cache_dir([a, b])
    assert first.parent == tmp_path / 'kernels'
    assert kernel_cache_dir([a, b]) == first
    (a / 'notes.txt').write_text('edited')
    assert kernel_cache_dir([a, b]) == first
    (b / 'sub' / 'kernels.py').write_text('X = 2\n')
    second = kernel_cache_dir([a, b])
    assert second != first
    (b / 'sub' / 'kernels.py').rename(b / 'kernels.py')  # the same bytes under another name
    assert kernel_cache_dir([a, b]) not in (first, second)
    assert kernel_cache_dir([a]) != kernel_cache_dir([a, b])
    assert kernel_cache_dir([a]) != kernel_cache_dir([b])


def test_old_versions_are_pruned_beyond_the_most_recent_and_the_recently_used(tmp_path):
    """A process deletes the cache directories of other versions beyond the KEEP most recently
    used, unless used within PRUNE_AFTER, and marks its own as used; nothing else goes."""
    kernels = tmp_path / 'kernels'
    hour = 3600.0
    now = time.time()

    def version(k: int, age: float) -> Path:
        path = kernels / f'{k:016x}'
        path.mkdir(parents=True)
        (path / 'index.nbi').write_text('')
        os.utime(path, (now - age, now - age))
        return path

    recent = [version(k, 60.0 * k) for k in range(1, 7)]  # used minutes ago: all kept
    stale = [version(k, hour * (k - 5)) for k in range(7, 10)]  # unused for 2 to 4 hours
    others = [kernels / 'notes', kernels / f'{99:016x}.tar']  # not the kernel cache's
    others[0].mkdir()
    others[1].write_text('')
    for path in others:
        os.utime(path, (now - 100 * hour, now - 100 * hour))
    current = kernel_cache_dir(rlgl_player.KERNEL_SOURCES).name
    version(int(current, 16), 100 * hour)  # this version's, last used days ago
    subprocess.run(
        [sys.executable, '-c', WHERE_KERNELS_GO.format(package='rlgl_player')],
        env={**os.environ, 'RLGL_KERNEL_CACHE': str(kernels)},
        check=True,
        capture_output=True,
    )
    assert all(path.exists() for path in recent + others)
    assert not any(path.exists() for path in stale)
    assert time.time() - (kernels / current).stat().st_mtime < hour  # marked as used
    # Only the KEEP most recently used stay once every other version is old.
    for k, path in enumerate(recent, 1):  # the same order, all unused for over 2 hours
        os.utime(path, (now - 2 * hour - 60.0 * k, now - 2 * hour - 60.0 * k))
    deleted = prune_kernel_caches(kernels / current)
    assert sorted(deleted) == sorted(recent[KEEP:]) and len(deleted) == len(recent) - KEEP
    assert all(path.exists() for path in recent[:KEEP] + others)
