"""The suite's clean-up of what killed ROS processes leave in /dev/shm (tests/fastdds_shm.py)."""

import fcntl
import os
import signal
import subprocess
import sys
import time

from fastdds_shm import SHM, fastdds_files, lock_holders, remove_abandoned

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
    # No discovery: a peer that mapped the killed one's segment would remove it itself.
    process = subprocess.Popen(
        [sys.executable, '-c', PARTICIPANT],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        env={**os.environ, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'OFF'},
    )
    assert process.stdout.readline() == b'up\n'
    return process


def own_segment(pid: int, timeout: float = 10.0) -> set[str]:
    """The participant segment whose lock process pid holds, and that lock (from /proc/locks):
    its own, whatever other processes make beside it meanwhile."""
    deadline = time.monotonic() + timeout
    while True:
        held = {inode for inode, pids in lock_holders().items() if pid in pids}
        with os.scandir(SHM) as entries:
            locks = {e.name for e in entries if e.name.endswith('_el') and e.inode() in held}
        segment = {n[:-3] for n in locks if len(n) == len('fastrtps_') + 16 + 3}
        if segment:
            return segment | {f'{name}_el' for name in segment}
        assert time.monotonic() < deadline, f'process {pid} holds no Fast DDS segment lock'
        time.sleep(0.05)


def test_the_files_of_a_killed_participant_are_removed_and_a_living_ones_kept():
    living, killed = start_participant(), start_participant()
    try:
        living_files, killed_files = own_segment(living.pid), own_segment(killed.pid)
        killed.send_signal(signal.SIGKILL)
        killed.wait()
        assert killed_files <= fastdds_files(), 'a killed participant leaves its files'
        segments = {name for name in living_files | killed_files if not name.endswith('_el')}

        assert remove_abandoned(only=segments, min_age=0) == sorted(killed_files)
        assert not killed_files & fastdds_files()
        assert living_files <= fastdds_files(), 'a living one keeps them'
        assert remove_abandoned(only=segments, min_age=0) == []
    finally:
        living.stdin.close()
        living.wait(timeout=30)
    assert living.returncode == 0


def test_only_old_unlocked_files_made_since_the_snapshot_are_removed(tmp_path):
    def segment(name, lock_suffix='_el', age=60.0):
        for path in (tmp_path / name, tmp_path / f'{name}{lock_suffix}'):
            path.write_bytes(b'')
            os.utime(path, (time.time() - age,) * 2)
        return name

    before = segment('fastrtps_00000000000000aa')
    gone = segment('fastrtps_00000000000000bb')
    held = segment('fastrtps_00000000000000cc')
    young = segment('fastrtps_00000000000000dd', age=1.0)
    port = segment('fastrtps_port7411', '_sl')
    (tmp_path / f'sem.{port}_mutex').write_bytes(b'')
    not_ours = tmp_path / 'fastrtps_not_a_segment_el'
    not_ours.write_bytes(b'')
    with open(tmp_path / f'{held}_el', 'rb') as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        assert remove_abandoned(only={port}, shm=tmp_path) == sorted([port, f'{port}_sl']) + [
            f'sem.{port}_mutex'
        ]
        removed = remove_abandoned(keep={before, f'{before}_el'}, shm=tmp_path)
    assert removed == [gone, f'{gone}_el']
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [before, f'{before}_el', held, f'{held}_el', young, f'{young}_el', not_ours.name]
    )
