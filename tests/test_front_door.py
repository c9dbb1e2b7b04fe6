"""./rlgl: usage on bad input, set-up that names the step that failed, set-up skipped when nothing
changed."""

import os
import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RLGL = ROOT / 'rlgl'


def run(args, cwd=ROOT, env=None, timeout=300):
    return subprocess.run(
        [str(args[0]), *args[1:]],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def test_unknown_command_prints_usage_and_fails():
    result = run([RLGL, 'frobnicate'])
    assert result.returncode == 2
    assert "unknown command 'frobnicate'" in result.stderr
    assert 'usage: ./rlgl COMMAND' in result.stderr


def test_no_command_prints_usage_and_fails():
    result = run([RLGL])
    assert result.returncode == 2
    assert 'usage: ./rlgl COMMAND' in result.stderr


def test_help_lists_the_commands():
    result = run([RLGL, '--help'])
    assert result.returncode == 0
    for command in ('setup', 'run', 'test'):
        assert f'\n  {command} ' in result.stdout


def test_setup_is_skipped_when_nothing_changed():
    """The suite runs inside a built workspace, so set-up must now find nothing to do."""
    result = run([RLGL, 'setup'])
    assert result.returncode == 0, result.stderr
    assert result.stderr.strip().splitlines() == ['rlgl: workspace ready']


def test_broken_install_step_names_the_step(tmp_path):
    """A requirement that cannot be installed stops set-up at that step, with its log."""
    shutil.copy(RLGL, tmp_path / 'rlgl')
    (tmp_path / 'requirements').mkdir()
    for name in ('ros-jazzy-wheels.txt', 'python.txt'):
        (tmp_path / 'requirements' / name).write_text('rlgl-no-such-package-anywhere==0.0.0\n')
    env = {k: v for k, v in os.environ.items() if k not in ('VIRTUAL_ENV', 'AMENT_PREFIX_PATH')}
    result = run([tmp_path / 'rlgl', 'setup'], cwd=tmp_path, env=env)
    assert result.returncode == 1
    assert "set-up step 'install pinned requirements' failed" in result.stderr
    assert 'rlgl-no-such-package-anywhere' in result.stderr
    assert not (tmp_path / 'install').exists(), 'set-up must stop at the failed step'


def test_no_tests_collected_is_a_failure():
    # a suite of its own, not one more xdist worker of this one
    env = {k: v for k, v in os.environ.items() if not k.startswith('PYTEST_XDIST')}
    result = run(  # -n 0: no xdist workers to bring up for nothing
        [RLGL, 'test', '-n', '0', 'tests/test_front_door.py', '-k', 'no_test_is_called_this'],
        env=env,
    )
    assert result.returncode == 1
    assert 'pytest collected no tests' in result.stderr


def test_every_command_of_the_cli_table_is_in_the_script_and_its_help():
    """./rlgl's case and usage list the same commands as rlgl_world.cli's table."""
    import re

    from rlgl_world.cli.__main__ import ALIASES, COMMANDS

    script = RLGL.read_text()
    case = re.search(r'\n    ((?:[a-z]+ \| )+[a-z]+)\)\n +setup; activate; exec python', script)
    assert case, 'the case line that hands commands to rlgl_world.cli'
    assert set(case.group(1).split(' | ')) == set(COMMANDS) | set(ALIASES)
    usage = run([RLGL, 'help']).stdout
    for command in (*COMMANDS, *ALIASES):
        assert f'\n  {command} ' in usage, command


def test_an_underlay_named_but_missing_is_refused(tmp_path):
    """RLGL_ROS_UNDERLAY given without a setup.bash: refused, not silently the ROS wheels."""
    env = {**os.environ, 'RLGL_ROS_UNDERLAY': str(tmp_path / 'no_ros')}
    result = run([RLGL, 'setup'], env=env)
    assert result.returncode == 2
    assert f'RLGL_ROS_UNDERLAY={tmp_path / "no_ros"}: no setup.bash there' in result.stderr


def test_the_workspace_keeps_its_compiled_kernels():
    """./rlgl caches the kernels in the workspace's build/kernels (they go with it), not in the
    user's ~/.cache, unless RLGL_KERNEL_CACHE says otherwise."""
    env = {k: v for k, v in os.environ.items() if k != 'RLGL_KERNEL_CACHE'}
    where = 'import numba, rlgl_world; print(numba.config.CACHE_DIR)'
    result = run([RLGL, 'shell', '-c', f'python -c "{where}"'], env=env)
    assert result.returncode == 0, result.stderr
    assert Path(result.stdout.split()[-1]).parent == ROOT / 'build' / 'kernels'
