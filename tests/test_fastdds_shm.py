"""The suite's clean-up of what killed ROS processes leave in /dev/shm (tests/fastdds_shm.py)."""

import signal
import subprocess
import sys
import time
from pathlib import Path

from fastdds_shm import SHM, fastdds_files, remove_abandoned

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


def held_locks(pid: int, timeout: float = 10.0) -> set[str]:
    """The Fast DDS lock files in /dev/shm that process pid holds flock'ed (by inode, from
    /proc/locks): its own, whatever other processes make beside it meanwhile. Waits until it
    holds its segment's."""
    deadline = time.monotonic() + timeout
    while True:
        inodes = {
            int(fields[5].split(':')[2])
            for fields in (line.split() for line in Path('/proc/locks').read_text().splitlines())
            if fields[1] == 'FLOCK' and fields[4] == str(pid)
        }
        held = {f.name for f in SHM.glob('fastrtps_*') if f.stat().st_ino in inodes}
        if segments(held):
            return held
        assert time.monotonic() < deadline, f'process {pid} holds no Fast DDS segment lock'
        time.sleep(0.05)


def segments(locks) -> set[str]:
    """The participant segments (not ports) of these lock files."""
    return {n[:-3] for n in locks if len(n) == len('fastrtps_') + 16 + 3 and n.endswith('_el')}


def test_the_files_of_a_killed_participant_are_removed_and_a_living_ones_kept():
    before = fastdds_files()
    living, killed = start_participant(), start_participant()
    try:
        living_locks, killed_locks = held_locks(living.pid), held_locks(killed.pid)
        # its segment and the segment's lock (its ports' files Fast DDS itself reuses: another
        # participant that opens a port nobody holds resets it)
        killed_files = {f for name in segments(killed_locks) for f in (name, f'{name}_el')}
        killed.send_signal(signal.SIGKILL)
        killed.wait()
        assert killed_files <= fastdds_files(), 'a killed participant leaves its files'

        removed = set(remove_abandoned(keep=before))
        assert killed_files - before <= removed and not removed & before
        assert not (killed_files - before) & fastdds_files()
        assert living_locks | segments(living_locks) <= fastdds_files(), 'a living one keeps them'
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
