"""The per-state minima of /world/stats (core.summary.StateMinima) against the paper's formulas,
looped over robots and pairs one by one (tests/references.py), and the summary's compiled pass
over the pairs (core.summary.pair_minima) against StateBarriers' arrays, bit for bit."""

import math

import numpy as np
import references as ref
from hypothesis import given
from hypothesis import strategies as st

from rlgl_player import braking
from rlgl_world.core.referee import Status
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.core.summary import (
    DISTANCE,
    H2,
    H4,
    VIOLATION_TOL,
    StateBarriers,
    SummaryBuilder,
    accel_limits_of,
    pair_minima,
)

SCENARIO = load_scenario(robots=5)
SPEED_LIMITS = np.array([r.speed_limit for r in SCENARIO.robots()])

robots = st.tuples(
    st.floats(0.2, 4.8),
    st.floats(0.2, 34.8),
    st.floats(-2, 2),
    st.floats(-2, 2),
    st.sampled_from([Status.PLAYING, Status.ELIMINATED, Status.FINISHED]),
)


def brute_force(P, V, status):
    sc, n = SCENARIO, len(P)
    live = [i for i in range(n) if status[i] != Status.ELIMINATED]
    dead = [i for i in range(n) if status[i] == Status.ELIMINATED]
    h1 = [v for i in live for v in ref.h1(P[i], sc.width, sc.length, sc.radius)]
    h3 = [v for i in live for v in ref.h3(V[i], SPEED_LIMITS[i])]
    h2 = [ref.h2(P[i], P[j], sc.d0) for i in live for j in live if i < j]
    h4 = [ref.h2(P[i], P[j], sc.d0) for i in live for j in dead]
    distance = [math.dist(P[i], P[j]) for i in range(n) for j in range(i + 1, n)]
    return [min(values, default=math.inf) for values in (h1, h2, h3, h4, distance)]


@ref.examples(200)
@given(st.lists(robots, min_size=5, max_size=5))
def test_minima_of_one_state_are_the_formulas_minima(rows):
    P = np.array([r[:2] for r in rows])
    V = np.array([r[2:4] for r in rows])
    status = np.array([r[4] for r in rows], dtype=np.int8)
    builder = SummaryBuilder(SCENARIO, range(1, 6), SPEED_LIMITS)
    minima = builder.add([0], [0.0], P[None], V[None], status[None])
    got = [minima.h1[0], minima.h2[0], minima.h3[0], minima.h4[0], minima.distance[0]]
    for name, value, want in zip(
        ('h1', 'h2', 'h3', 'h4', 'distance'), got, brute_force(P, V, status)
    ):
        assert math.isclose(value, want, rel_tol=1e-12, abs_tol=1e-12), name


def test_a_chunk_gives_one_minimum_per_state_and_inf_where_there_is_no_pair():
    """All dead but one: no h2 pair, an h4 per dead robot; all alive: no h4."""
    P = np.array([[[1.0 + i, 2.0 + 3 * i] for i in range(5)]] * 2)
    V = np.zeros_like(P)
    status = np.array(
        [[Status.PLAYING] * 5, [Status.PLAYING] + [Status.ELIMINATED] * 4], dtype=np.int8
    )
    minima = SummaryBuilder(SCENARIO, range(1, 6), SPEED_LIMITS).add(
        [0, 1], [0.0, 0.01], P, V, status
    )
    assert minima.h4[0] == math.inf and math.isfinite(minima.h2[0])
    assert minima.h2[1] == math.inf and math.isfinite(minima.h4[1])
    assert minima.distance[0] == minima.distance[1] == math.dist(P[0][0], P[0][1])


# Few distinct coordinates: ties and disks just touching (2 r0 = 0.6 apart) come up often; NaN and
# inf too.
coordinate = st.one_of(
    st.sampled_from([0.0, 0.2, 0.5, 0.6, 0.7, 0.9, 1.2, 2.5, 4.8, math.nan, math.inf]),
    st.floats(0, 5),
)
speed = st.one_of(st.sampled_from([0.0, 0.5, -0.5, math.nan]), st.floats(-2, 2))
statuses = st.sampled_from([Status.PLAYING, Status.ELIMINATED, Status.FINISHED, Status.FAULT])


@st.composite
def chunks(draw):
    """(scenario, ids, speed limits, P, V, status) of C states of N robots, the robots in any
    order (the braking family's pair barrier orders a pair by id)."""
    family = draw(st.sampled_from(['paper', 'braking']))
    n, c = draw(st.integers(1, 7)), draw(st.integers(1, 3))
    P = np.array(draw(st.lists(st.tuples(coordinate, coordinate), min_size=n * c, max_size=n * c)))
    V = np.array(draw(st.lists(st.tuples(speed, speed), min_size=n * c, max_size=n * c)))
    status = np.array(draw(st.lists(statuses, min_size=n * c, max_size=n * c)), dtype=np.int8)
    sc = load_scenario(robots=n, barrier=family)
    order = np.array(draw(st.permutations(range(n))), dtype=int)
    robots = sc.robots()
    ids = np.array([robots[k].robot_id for k in order])
    speed_limits = np.array([robots[k].speed_limit for k in order])
    return sc, ids, speed_limits, P.reshape(c, n, 2), V.reshape(c, n, 2), status.reshape(c, n)


def per_state(values, finite=False):
    values = values.reshape(len(values), -1)
    if finite:
        values = np.where(np.isfinite(values), values, np.inf)
    return np.fmin.reduce(values, axis=1, initial=np.inf)


def state_barriers(sc, ids, speed_limits, P, V, status):
    with np.errstate(invalid='ignore'):  # inf - inf: NaN, as the kernel makes it too
        return StateBarriers(sc, ids, speed_limits, accel_limits_of(sc, ids), P, V, status)


@ref.examples(300)
@given(chunks())
def test_the_pairs_compiled_pass_is_state_barriers_bit_for_bit(chunk):
    sc, ids, speed_limits, P, V, status = chunk
    b = state_barriers(*chunk)
    lowest, finite, below, close, ever_close = pair_minima(
        sc.barrier == 'braking',
        ids.astype(np.int64),
        np.ascontiguousarray(P[..., 0]),
        np.ascontiguousarray(P[..., 1]),
        np.ascontiguousarray(V[..., 0]),
        np.ascontiguousarray(V[..., 1]),
        accel_limits_of(sc, ids),
        ~b.out,
        status == Status.ELIMINATED,
        sc.d0,
        sc.collision_distance,
        sc.radius,
        sc.kappa_low,
        braking.DIRECTIONS,
    )
    upper = np.triu(np.ones(P.shape[1:2] * 2, dtype=bool), 1)
    for row, values in ((H2, b.h2), (H4, b.h4), (DISTANCE, b.distance)):
        np.testing.assert_array_equal(lowest[row], per_state(values))
        np.testing.assert_array_equal(finite[row], per_state(values, finite=True))
    for row, values in ((H2, b.h2), (H4, b.h4)):
        np.testing.assert_array_equal(below[row], (values < -VIOLATION_TOL).any(axis=(1, 2)))
    overlapping = (b.distance < 2 * sc.radius) & upper
    np.testing.assert_array_equal(close, overlapping.sum(axis=(1, 2)))
    np.testing.assert_array_equal(ever_close, overlapping.any(axis=0))


@ref.examples(200)
@given(chunks())
def test_the_summary_of_the_pairs_is_read_off_state_barriers_arrays(chunk):
    """SummaryBuilder's minima (with the state and every pair that holds them), violations and
    overlaps, against the same taken from StateBarriers' arrays of the whole chunk."""
    sc, ids, speed_limits, P, V, status = chunk
    builder = SummaryBuilder(sc, ids, speed_limits)
    with np.errstate(invalid='ignore'):  # inf - inf in the arrays of a state
        builder.add(np.arange(len(P)), np.arange(len(P)) * sc.dt, P, V, status)
    got = builder.summary()
    b = state_barriers(*chunk)
    upper = np.triu(np.ones(P.shape[1:2] * 2, dtype=bool), 1)

    def smallest(values, symmetric):
        per = per_state(values, finite=True)
        value = per.min(initial=np.inf)
        if not np.isfinite(value):
            return None, None, []
        s = int(np.flatnonzero(per == value)[0])
        pairs = {
            tuple(sorted((ids[i], ids[j]))) if symmetric else (ids[i], ids[j])
            for i, j in np.argwhere(values[s] == value)
        }
        return value, s, [list(p) for p in sorted(pairs)]

    for entry, values, symmetric in (
        (got['min_h']['h2'], np.where(upper, b.h2, np.nan), True),
        (got['min_h']['h4'], b.h4, False),
        (got['min_distance'], np.where(upper, b.distance, np.nan), True),
    ):
        assert (entry['value'], entry['step'], entry['pairs']) == smallest(values, symmetric)
    for name, values in (('h2', b.h2), ('h4', b.h4)):
        below = (values < -VIOLATION_TOL).any(axis=(1, 2))
        assert got['violations_by_h'][name] == below.sum()
    overlapping = (b.distance < 2 * sc.radius) & upper
    assert got['overlaps'] == (overlapping.sum(axis=(1, 2)) > 0).sum()
    assert got['overlap_pair_steps'] == overlapping.sum()
    assert got['overlap_pairs'] == sorted(
        [int(ids[i]), int(ids[j])] for i, j in np.argwhere(overlapping.any(axis=0))
    )


def test_a_robot_finished_and_faulted_at_one_step_keeps_its_finish_reason():
    """Reasons were looked up by (robot, step) alone: the FAULT verdict's replaced the finish's."""
    from rlgl_world.core.referee import Verdict, VerdictKind

    builder = SummaryBuilder(SCENARIO, range(1, 6), SPEED_LIMITS)
    P = np.array([[[0.5 + i, 2.0 + 3 * i] for i in range(5)]] * 2)
    status = np.full((2, 5), Status.PLAYING, dtype=np.int8)
    status[1, 2] = Status.FINISHED
    builder.add([0, 1], [0.0, 0.01], P, np.zeros_like(P), status)
    builder.add_verdicts(
        [
            Verdict(3, VerdictKind.FINISHED, 0.01, 1, 0.5, 'p_y = 25.0 >= G_y = 25'),
            Verdict(3, VerdictKind.FAULT, 0.01, 1, 0.5, 'no command in 10 s'),
        ]
    )
    summary = builder.summary()
    assert [(e['id'], e['reason']) for e in summary['finished']] == [(3, 'p_y = 25.0 >= G_y = 25')]
    assert not summary['notes']
