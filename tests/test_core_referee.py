import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rlgl_doll.schedule import Schedule
from rlgl_world.core.referee import Referee, Status, VerdictKind

REF = Referee(Schedule.paper(), finish_y=25.0, speed_tol=0.01, duration=80.0)
IDS = np.array([1, 2, 3])


def judge(t, pos, vel, status=None):
    status = np.zeros(3, dtype=np.int8) if status is None else status
    return REF.judge(
        int(round(t / 0.01)), t, IDS, np.array(pos, float), np.array(vel, float), status
    ), status


def test_movement_in_red_eliminates_rest_is_fine():
    v, st = judge(7.0, [[1, 5], [2, 5], [3, 5]], [[0, 0.02], [0, 0.009], [0.0071, 0.0071]])
    assert [(x.robot_id, x.kind) for x in v] == [
        (1, VerdictKind.ELIMINATED),
        (3, VerdictKind.ELIMINATED),
    ]
    assert list(st) == [
        Status.ELIMINATED,
        Status.PLAYING,
        Status.ELIMINATED,
    ]  # speed is |v|: 0.01004 > 0.01
    assert 'red' in v[0].reason and v[0].speed == 0.02


def test_window_is_from_red_until_next_green():
    moving = [[1, 5], [2, 5], [3, 5]], [[0, 1.0]] * 3
    assert judge(6.99, *moving)[0] == []  # green
    assert len(judge(7.0, *moving)[0]) == 3  # first look at t_r_k
    assert len(judge(7.99, *moving)[0]) == 3  # last look before t_g_{k+1}
    assert judge(8.0, *moving)[0] == []  # green again
    assert judge(70.0, *moving)[0] == []  # last green never ends


def test_finish_and_order_of_checks():
    pos = [[1, 25.0], [2, 24.99], [3, 26]]
    v, st = judge(30.0, pos, [[0, 1.0]] * 3)  # green: 1 and 3 finish
    assert [(x.robot_id, x.kind) for x in v] == [
        (1, VerdictKind.FINISHED),
        (3, VerdictKind.FINISHED),
    ]
    # red sample: a moving PLAYING robot past the line is eliminated (elimination first)
    v, st = judge(31.0, pos, [[0, 1.0]] * 3)
    assert [(x.robot_id, x.kind) for x in v] == [
        (1, VerdictKind.ELIMINATED),
        (2, VerdictKind.ELIMINATED),
        (3, VerdictKind.ELIMINATED),
    ]
    # a robot FINISHED earlier is never checked for movement again
    v, st = judge(
        31.0,
        pos,
        [[0, 1.0]] * 3,
        np.array([Status.FINISHED, Status.PLAYING, Status.ELIMINATED], np.int8),
    )
    assert [(x.robot_id, x.kind) for x in v] == [(2, VerdictKind.ELIMINATED)]


def test_game_end_rule():
    vel0 = np.zeros((3, 2))
    assert REF.game_over(80.0, vel0, np.zeros(3, np.int8))
    assert not REF.game_over(79.99, vel0, np.zeros(3, np.int8))
    st = np.array([Status.FINISHED, Status.ELIMINATED, Status.FINISHED], np.int8)
    assert REF.game_over(50.0, vel0, st)
    assert not REF.game_over(50.0, np.array([[0, 0.5], [0, 0], [0, 0]]), st)


def test_every_rule_exactly_at_its_threshold():
    """Each rule on its boundary value and one float step past it."""
    tol = REF.speed_tol
    above = np.nextafter(tol, 1.0)
    # moving means |v| > speed_tol: exactly the tolerance is at rest
    v, st = judge(7.0, [[1, 5], [2, 5], [3, 5]], [[0, tol], [0, above], [tol, 0]])
    assert [x.robot_id for x in v] == [2] and list(st) == [
        Status.PLAYING,
        Status.ELIMINATED,
        Status.PLAYING,
    ]
    # the red window opens TIME_TOL (1e-9 s) before t_r_k and closes the same before t_g_k+1
    moving = [[1, 5], [2, 5], [3, 5]], [[0, 1.0]] * 3
    assert len(judge(7.0 - 0.5e-9, *moving)[0]) == 3
    assert judge(7.0 - 2e-9, *moving)[0] == []
    assert judge(8.0 - 0.5e-9, *moving)[0] == []
    assert len(judge(8.0 - 2e-9, *moving)[0]) == 3
    # finish means p_y >= G_y
    below = np.nextafter(25.0, 0.0)
    v, st = judge(30.0, [[1, 25.0], [2, below], [3, 5]], np.zeros((3, 2)))
    assert [(x.robot_id, x.kind) for x in v] == [(1, VerdictKind.FINISHED)]
    # the game ends at t >= duration (within TIME_TOL), or once every finished robot has
    # |v| <= speed_tol with nobody playing
    playing = np.zeros(3, np.int8)
    assert REF.game_over(80.0 - 0.5e-9, np.zeros((3, 2)), playing)
    assert not REF.game_over(80.0 - 2e-9, np.zeros((3, 2)), playing)
    done = np.array([Status.FINISHED, Status.ELIMINATED, Status.FINISHED], np.int8)
    assert REF.game_over(50.0, np.array([[0, tol], [0, 5.0], [0, 0]]), done)
    assert not REF.game_over(50.0, np.array([[0, above], [0, 0], [0, 0]]), done)


def judge_by_numpy(t, ids, positions, velocities, status):
    """Referee.judge's rules as whole-array numpy expressions (what it computed before its
    kernel): the reference for the property test below."""
    speeds = np.sqrt(np.einsum('ij,ij->i', velocities, velocities))
    eliminated = np.zeros(len(status), bool)
    if not REF.schedule.phase_at(t).green:
        eliminated = (status == Status.PLAYING) & (speeds > REF.speed_tol)
    status[eliminated] = Status.ELIMINATED
    finished = (status == Status.PLAYING) & (positions[:, 1] >= REF.finish_y)
    status[finished] = Status.FINISHED
    return [
        (int(ids[i]), VerdictKind.ELIMINATED, speeds[i]) for i in np.flatnonzero(eliminated)
    ] + [(int(ids[i]), VerdictKind.FINISHED, speeds[i]) for i in np.flatnonzero(finished)]


speed_near_tol = st.sampled_from([0.0, -0.0, 0.01, 0.00999, 0.0100001, 0.0071, np.nan])


@given(
    n=st.integers(1, 8),
    t=st.sampled_from([3.0, 7.0, 7.5, 70.0]),
    data=st.data(),
)
def test_judge_is_the_numpy_rules_bit_for_bit(n, t, data):
    """Who is eliminated or finished, in which order, at which speed (to the bit), and the
    statuses left, as the numpy expressions give them; speeds and lines on their thresholds,
    NaN and -0.0 included."""

    def column(elements):
        return np.array(data.draw(st.lists(elements, min_size=n, max_size=n)), float)

    velocity = st.one_of(speed_near_tol, st.floats(-2.0, 2.0))
    velocities = np.stack([column(velocity), column(velocity)], axis=1)
    y = st.one_of(st.sampled_from([25.0, np.nextafter(25.0, 0.0), np.nan]), st.floats(0, 30))
    positions = np.stack([column(st.floats(-5, 5)), column(y)], axis=1)
    status = np.array(
        data.draw(st.lists(st.sampled_from(Status.ALL), min_size=n, max_size=n)), np.int8
    )
    ids = np.arange(1, n + 1)
    expected_status = status.copy()
    expected = judge_by_numpy(t, ids, positions, velocities, expected_status)
    verdicts = REF.judge(int(round(t / 0.01)), t, ids, positions, velocities, status)
    assert [(v.robot_id, v.kind) for v in verdicts] == [e[:2] for e in expected]
    assert [np.float64(v.speed).tobytes() for v in verdicts] == [e[2].tobytes() for e in expected]
    assert status.tobytes() == expected_status.tobytes()
