import os

import fastdds_shm
import pytest
from hypothesis import HealthCheck, settings

_FASTDDS_FILES_BEFORE = pytest.StashKey[set]()

# CI: the same examples on every run, so that a failure on a clean clone reproduces anywhere.
# `./rlgl test --thorough`: ten times the examples, fresh random ones each run, failures kept in
# .hypothesis/ and replayed first next time.
settings.register_profile(
    'ci',
    derandomize=True,
    database=None,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
settings.register_profile(
    'thorough',
    derandomize=False,
    deadline=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow],
)
PROFILE = os.environ.get('RLGL_TEST_PROFILE', 'ci')
settings.load_profile(PROFILE)


def pytest_sessionstart(session):
    if not hasattr(session.config, 'workerinput'):  # once, in the process that runs the session
        session.config.stash[_FASTDDS_FILES_BEFORE] = fastdds_shm.fastdds_files()


def pytest_sessionfinish(session):
    """The suite kills launchers and workers on purpose (SIGKILL): the shared-memory files they
    leave in /dev/shm are removed, those of processes that still live or were there before
    the session kept."""
    before = session.config.stash.get(_FASTDDS_FILES_BEFORE, None)
    if before is not None:
        fastdds_shm.remove_abandoned(keep=before)


def pytest_report_header(config):
    return f'hypothesis profile: {PROFILE} (examples x{examples_scale()})'


def examples_scale() -> int:
    return 10 if PROFILE == 'thorough' else 1


@pytest.fixture
def ros():
    """A private rclpy context and executor for one test (see ros_support.RosSession)."""
    from ros_support import RosSession

    session = RosSession()
    yield session
    session.close()


#: pytest-xdist's name for this process ('gw0', 'gw1', ...), None when pytest runs alone.
XDIST_WORKER = os.environ.get('PYTEST_XDIST_WORKER')
if XDIST_WORKER is not None:
    # A ROS domain per worker, reserved for its life (ros_domains), so that neither the other
    # workers nor another suite or game beside it can hear its games; the first free one from
    # the suite's own + the worker's number on, within 1..100 (the underlay's games take 101 up).
    # Set before anything here starts DDS.
    import ros_domains

    first = int(os.environ.get('ROS_DOMAIN_ID') or 1) - 1 + int(XDIST_WORKER[2:])
    WORKER_DOMAIN, _reservation = ros_domains.reserve((first + i) % 100 + 1 for i in range(100))
    os.environ['ROS_DOMAIN_ID'] = WORKER_DOMAIN


def pytest_collection_modifyitems(items):
    # The `underlay` tests wait on subprocesses (underlay_flows) that run while the rest of the
    # suite does. Alone, pytest starts them with the session and runs those tests last. Under
    # xdist (--dist loadfile, in collection order) their file goes first, to the first worker,
    # whose first test starts them: the other workers go on meanwhile.
    underlay_first = XDIST_WORKER is not None
    items.sort(key=lambda item: (item.get_closest_marker('underlay') is None) == underlay_first)


@pytest.fixture(scope='session', autouse=XDIST_WORKER is None)
def underlay_flows(request, tmp_path_factory):
    """The subprocesses of the selected `underlay` tests (tests/test_ros_underlay.py), started
    on first use (alone: before the first test of the session) and killed at the session's end;
    None when none is selected."""
    selected = [item for item in request.session.items if item.get_closest_marker('underlay')]
    if not selected:
        yield None
        return
    flows = selected[0].module.Flows(tmp_path_factory, {item.originalname for item in selected})
    try:
        yield flows
    finally:
        flows.stop()
