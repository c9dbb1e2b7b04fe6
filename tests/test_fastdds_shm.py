"""The suite's clean-up of what killed ROS processes leave in /dev/shm (tests/fastdds_shm.py)."""

import signal
import subprocess
import sys
import time

from fastdds_shm import fastdds_files, remove_abandoned

# A participant that lives until killed: its node and a publisher (Fast DDS's shared-memory
# transport makes its segment and a port at once).
PARTICIPANT = """
import sys, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('shm_probe')
node.create_publisher(String, 'shm_probe', 1)
print('up', flush=True)
sys.stdin.read()
"""


def start_participant():
    process = subprocess.Popen(
        [sys.executable, '-c', PARTICIPANT], stdin=subprocess.PIPE, stdout=subprocess.PIPE
    )
    assert process.stdout.readline() == b'up\n'
    return process


def wait_for_new_files(before: set[str], timeout: float = 10.0) -> set[str]:
    deadline = time.monotonic() + timeout
    while not (new := fastdds_files() - before):
        assert time.monotonic() < deadline, 'the participant made no file in /dev/shm'
        time.sleep(0.05)
    return new


def segments(names) -> set[str]:
    """The participants' segments among names (not their locks, not the ports)."""
    return {n for n in names if n.startswith('fastrtps_') and len(n) == len('fastrtps_') + 16}


def test_the_files_of_a_killed_participant_are_removed_and_a_living_ones_kept():
    before = fastdds_files()
    living = start_participant()
    try:
        living_segment = segments(wait_for_new_files(before))
        killed = start_participant()
        killed_segment = segments(wait_for_new_files(before | living_segment)) - living_segment
        assert len(living_segment) == len(killed_segment) == 1
        killed.send_signal(signal.SIGKILL)
        killed.wait()
        left = fastdds_files() - before
        assert killed_segment < left, 'a killed participant leaves its files'

        removed = set(remove_abandoned(keep=before))
        assert killed_segment | {f'{name}_el' for name in killed_segment} <= removed <= left
        assert living_segment <= fastdds_files()
        assert remove_abandoned(keep=before) == []
    finally:
        living.stdin.close()
        living.wait(timeout=30)
    assert living.returncode == 0


def test_only_unlocked_files_made_since_the_snapshot_are_removed(tmp_path):
    import fcntl

    def segment(name, lock_suffix='_el'):
        (tmp_path / name).write_bytes(b'')
        (tmp_path / f'{name}{lock_suffix}').write_bytes(b'')
        return name

    old = segment('fastrtps_00000000000000aa')
    gone = segment('fastrtps_00000000000000bb')
    held = segment('fastrtps_00000000000000cc')
    port = segment('fastrtps_port7411', '_sl')
    (tmp_path / f'sem.{port}_mutex').write_bytes(b'')
    other = tmp_path / 'fastrtps_not_a_segment_el'
    other.write_bytes(b'')
    with open(tmp_path / f'{held}_el', 'rb') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        removed = remove_abandoned(keep={old, f'{old}_el'}, shm=tmp_path)
    assert sorted(removed) == sorted([gone, f'{gone}_el', port, f'{port}_sl', f'sem.{port}_mutex'])
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [old, f'{old}_el', held, f'{held}_el', other.name]
    )
