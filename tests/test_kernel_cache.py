"""Compiled kernels never outlive the sources they were compiled from (rlgl_player.kernel_cache):
numba checks a cached kernel against its own file only, so an edit of a module whose functions or
constants another module's kernel compiled in went unseen."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import rlgl_doll
import rlgl_player
import rlgl_world
from rlgl_player import braking
from rlgl_player.kernel_cache import kernel_cache_dir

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


def pair_h2(beta: float) -> float:
    """What PAIR_H2 must print with braking.BETA = beta."""
    return braking.pair_barrier(
        0.0, 0.0, 0.5, 0.0, 0.3, 1.0, 0.0, -0.5, 0.0, 0.3, 0.65, 0.8, beta, braking.DIRECTIONS
    )[0]


def test_an_edit_of_a_module_another_kernel_compiled_in_is_compiled_anew(tmp_path):
    packages = tmp_path / 'packages'
    for package in (rlgl_doll, rlgl_player, rlgl_world):
        source = Path(package.__file__).parent
        shutil.copytree(
            source, packages / source.name, ignore=shutil.ignore_patterns('__pycache__')
        )
    env = {
        **os.environ,
        'PYTHONPATH': os.pathsep.join([str(packages), os.environ.get('PYTHONPATH', '')]),
        'RLGL_KERNEL_CACHE': str(tmp_path / 'kernels'),
    }

    def run():
        out = subprocess.run(
            [sys.executable, '-c', PAIR_H2], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
        assert Path(out[1]).parent == tmp_path / 'kernels', 'the cache is not where it is asked'
        return float(out[0])

    assert run() == pair_h2(braking.BETA)
    module = packages / 'rlgl_player' / 'braking.py'
    text = module.read_text()
    assert '\nBETA = 0.9\n' in text
    module.write_text(text.replace('\nBETA = 0.9\n', '\nBETA = 0.5\n'))
    assert pair_h2(0.5) != pair_h2(0.9)
    assert run() == pair_h2(0.5)  # not the kernel compiled with BETA = 0.9
    assert not list(packages.rglob('*.nbi')), 'kernels cached beside the sources'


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
    assert np.unique([str(kernel_cache_dir([root])) for root in (a, b)]).size == 2
