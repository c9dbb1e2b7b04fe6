"""ROS domains for the tests' games, each reserved by a lock of ours for as long as its file
stays open: two test processes, or a test and a game running beside the suite, never share one."""

import fcntl

from rlgl_world.ros import launcher


def reserve(domains):
    """(domain, reservation file) for the first of `domains` that no one has reserved and on
    which no game runs now (its domain_lock is free)."""
    domains = [str(d) for d in domains]
    for domain in domains:
        game_lock = launcher.domain_lock_path(domain)
        # flock: another open file, in this process or not, cannot take it too.
        reservation = open(game_lock.with_suffix('.reserved'), 'a')  # noqa: SIM115
        try:
            fcntl.flock(reservation, fcntl.LOCK_EX | fcntl.LOCK_NB)
            with open(game_lock, 'a') as game:
                fcntl.flock(game, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            reservation.close()
            continue
        return domain, reservation
    raise AssertionError(f'no free ROS domain among {domains[0]}..{domains[-1]}')
