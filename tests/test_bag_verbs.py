"""`./rlgl bag info` (like `ros2 bag info`) against recorded bags, complete and cut off, and
what is not a bag; the old names `echo` and `replay` are aliases of `topic echo`, `bag play`."""

import math
import re
import shutil
import subprocess
import sys

import pytest

from rlgl_doll import topics
from rlgl_world.offline.bag_types import iter_raw_messages

CLI = [sys.executable, '-m', 'rlgl_world.cli']


def cli(*args, timeout=60):
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp('info') / 'bag'
    result = cli(
        'run', '--robots', '2', '--duration', '3', '--no-progress', '--out', str(out), timeout=120
    )
    assert result.returncode == 0, result.stderr
    return out


def counted(bag):
    counts = {}
    for raw in iter_raw_messages(bag):
        counts[raw.topic] = counts.get(raw.topic, 0) + 1
    return counts


TOPIC_LINE = re.compile(
    r'Topic: (\S+) \| Type: (\S+) \| Count: (\d+) \| Serialization Format: cdr \| QoS: (.+)$'
)


def topic_lines(text):
    return {m.group(1): m.groups()[1:] for m in map(TOPIC_LINE.search, text.splitlines()) if m}


def test_bag_info_of_a_complete_bag(recorded):
    result = cli('bag', 'info', str(recorded))
    assert result.returncode == 0, result.stderr
    fields = dict(
        line.split(':', 1) for line in result.stdout.splitlines() if not line.startswith(' ')
    )
    assert fields['Files'].strip() == 'bag.mcap'
    assert fields['Storage id'].strip() == 'mcap'
    assert fields['Duration'].strip() == '3.000000000s'
    assert fields['Start'].strip().startswith('0.000000000s')
    assert fields['End'].strip() == '3.000000000s'
    counts = counted(recorded)
    assert int(fields['Messages']) == sum(counts.values())
    assert re.fullmatch(r' +\d+\.\d (KiB|MiB)', fields['Bag size'])
    lines = topic_lines(result.stdout)
    game = {t.name: t for t in topics.game_topics([1, 2])}
    assert set(lines) == set(game)  # a topic without messages (no verdict) is listed too
    assert {t: int(c) for t, (_, c, _) in lines.items() if int(c)} == counts
    for name, (type_name, _, qos) in lines.items():
        t = game[name]
        assert type_name == t.type_name
        durability = 'transient_local' if t.latched else 'volatile'
        assert qos == f'reliable, {durability}, keep_last {t.depth}', name


def test_bag_info_of_a_bag_cut_off_mid_game(recorded, tmp_path):
    """What a killed recorder leaves: no metadata.yaml, the file ends mid-record."""
    cut = tmp_path / 'cut'
    cut.mkdir()
    data = (recorded / 'bag.mcap').read_bytes()
    (cut / 'cut.mcap').write_bytes(data[: len(data) // 2])
    result = cli('bag', 'info', str(cut))
    assert result.returncode == 0, result.stderr
    assert 'no metadata.yaml (the recorder was killed)' in result.stdout
    counts = counted(cut)
    assert 0 < sum(counts.values()) < sum(counted(recorded).values())
    lines = topic_lines(result.stdout)
    assert {t: int(c) for t, (_, c, _) in lines.items() if int(c)} == counts
    assert lines['/doll/light'][2] == 'reliable, transient_local, keep_last 1'
    duration = float(re.search(r'Duration: +([\d.]+)s', result.stdout).group(1))
    assert 0 <= duration < 3.0 and math.isfinite(duration)


def test_bag_info_refuses_what_is_not_a_bag(tmp_path):
    empty = tmp_path / 'empty'
    empty.mkdir()
    broken = tmp_path / 'broken'
    broken.mkdir()
    (broken / 'metadata.yaml').write_text('rosbag2_bagfile_information: [not, a, mapping]\n')
    for path, message in (
        (tmp_path / 'nothing', 'no such file or directory'),
        (empty, 'not a bag (no metadata.yaml, no .mcap file)'),
        (broken, 'cannot read it as a bag'),
    ):
        result = cli('bag', 'info', str(path))
        assert result.returncode == 2, path
        assert f'{path}: {message}' in result.stderr
        assert 'Traceback' not in result.stderr


def test_the_old_names_are_aliases():
    for alias, verb in ((['echo'], ['topic', 'echo']), (['replay'], ['bag', 'play'])):
        assert cli(*alias, '--help').stdout == cli(*verb, '--help').stdout


def test_bag_info_of_a_bag_copied_elsewhere(recorded, tmp_path):
    """A bag is its directory: moved, it still describes itself (file sizes included)."""
    moved = tmp_path / 'moved'
    shutil.copytree(recorded, moved)
    assert cli('bag', 'info', str(moved)).stdout == cli('bag', 'info', str(recorded)).stdout


def test_bag_info_names_the_qos_of_a_metadata_version_before_9(recorded, tmp_path):
    """Before version 9, metadata.yaml keeps the QoS as one YAML string of rmw enum numbers (as
    rosbag2 of Humble and Iron writes it): shown by name, as ros2 bag info does."""
    import yaml

    old = tmp_path / 'old'
    shutil.copytree(recorded, old)
    metadata = yaml.safe_load((old / 'metadata.yaml').read_text())
    info = metadata['rosbag2_bagfile_information']
    info['version'] = 8
    for entry in info['topics_with_message_count']:
        meta = entry['topic_metadata']
        [profile] = meta['offered_qos_profiles']
        latched = profile['durability'] == 'transient_local'
        numbers = {'history': 1, 'reliability': 1, 'durability': 1 if latched else 2}
        meta['offered_qos_profiles'] = yaml.safe_dump([{**profile, **numbers, 'liveliness': 1}])
    (old / 'metadata.yaml').write_text(yaml.safe_dump(metadata))
    result = cli('bag', 'info', str(old))
    assert result.returncode == 0, result.stderr
    assert topic_lines(result.stdout) == topic_lines(cli('bag', 'info', str(recorded)).stdout)


def test_a_file_cut_anywhere_is_said_to_be_cut_off(recorded, tmp_path):
    """Wherever a killed writer's file ends (inside its first chunk too, whose length then runs
    past the end of the file: it was said to be damaged), it is said to be cut off."""
    from rlgl_world.offline.bag_types import MCAP_MAGIC

    data = (recorded / 'bag.mcap').read_bytes()
    cut = tmp_path / 'cut.mcap'
    for size in range(len(MCAP_MAGIC) + 1, len(data) - 1, max(1, len(data) // 300)):
        cut.write_bytes(data[:size])
        ends = []
        for _ in iter_raw_messages(cut, ends):
            pass
        assert ends[0].problem.endswith(': cut off'), (size, ends[0].problem)
