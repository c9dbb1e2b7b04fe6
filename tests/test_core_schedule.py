import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from rlgl_doll.schedule import TIME_TOL, Schedule


def test_paper_schedule_phases():
    s = Schedule.paper()
    assert s.green[:3] == (0.0, 8.0, 16.0) and s.red[:3] == (7.0, 15.0, 23.0)
    assert s.green[-1] == 64.0 and math.isinf(s.red[-1]) and s.n_phases == 9
    ph = s.phase_at(0.0)
    assert (ph.k, ph.green, ph.start, ph.next_change) == (1, True, 0.0, 7.0)
    ph = s.phase_at(7.0)
    assert (ph.k, ph.green, ph.start, ph.next_change) == (1, False, 7.0, 8.0)
    assert s.phase_at(7.9999).green is False
    assert s.phase_at(8.0).k == 2 and s.phase_at(8.0).green
    ph = s.phase_at(70.0)
    assert ph.k == 9 and ph.green and math.isinf(ph.next_change)
    assert s.current_red(5.0) == 7.0 and s.current_red(7.5) == 7.0 and s.next_green(7.5) == 8.0


def test_step_times_land_in_right_phase():
    s = Schedule.paper()
    dt = 0.01
    for boundary, green_after in ((7.0, False), (8.0, True), (63.0, False), (64.0, True)):
        k = round(boundary / dt)
        assert s.phase_at(k * dt).green is green_after
        assert s.phase_at((k - 1) * dt).green is (not green_after)
    # a time a few ulps below a boundary already counts as reached
    assert s.phase_at(math.nextafter(7.0, 0.0)).green is False
    assert s.phase_at(6.9999).green is True


@pytest.mark.parametrize(
    'green,red,word',
    [
        ((1.0, 8.0), (7.0, math.inf), 'green\\[1\\]'),
        ((0.0, 8.0), (9.0, math.inf), 'green\\[2\\]'),
        ((0.0, 8.0), (7.0, 20.0), 'last red'),
        ((0.0, 8.0), (math.inf, math.inf), 'red\\[1\\]'),
        ((0.0,), (7.0, math.inf), 'pair up'),
    ],
)
def test_schedule_validation(green, red, word):
    with pytest.raises(ValueError, match=word):
        Schedule(green=green, red=red)


def test_schedule_dict_round_trip():
    s = Schedule.paper()
    assert Schedule.from_dict(s.to_dict()) == s
    assert Schedule.from_dict('paper') == s
    with pytest.raises(ValueError, match='red\\[2\\]'):
        Schedule.from_dict({'green': [0, 8], 'red': [7, 'never']})


def phase_by_definition(s: Schedule, t: float) -> tuple:
    """(k, green, start, next_change) at t, straight from Assumption as:red-green-time: phase k
    is [t_g_k, t_g_{k+1}), green before t_r_k, a boundary b reached at t >= b - TIME_TOL."""
    reached = [k for k in range(s.n_phases) if t + TIME_TOL >= s.green[k]]
    k = reached[-1] if reached else 0
    following = s.green[k + 1] if k + 1 < s.n_phases else math.inf
    if t + TIME_TOL >= s.red[k]:
        return (k + 1, False, s.red[k], following)
    return (k + 1, True, s.green[k], s.red[k])


@st.composite
def schedules_and_times(draw):
    gaps = draw(st.lists(st.floats(1e-3, 20.0), min_size=1, max_size=17))
    times = [0.0]
    for gap in gaps:
        times.append(times[-1] + gap)
    times = times if len(times) % 2 == 0 else times[:-1]
    s = Schedule(green=tuple(times[0::2]), red=tuple(times[1:-1:2]) + (math.inf,))
    boundary = draw(st.sampled_from(times))
    near = boundary + draw(st.sampled_from((-1e-6, -2e-9, -5e-10, 0.0, 5e-10, 1e-6)))
    t = draw(st.one_of(st.just(near), st.floats(-1.0, times[-1] + 10.0)))
    return s, t


@given(schedules_and_times())
def test_phase_at_is_the_definition(case):
    s, t = case
    ph = s.phase_at(t)
    assert (ph.k, ph.green, ph.start, ph.next_change) == phase_by_definition(s, t)
