import time
from pathlib import Path

import numpy as np
import pytest

from rlgl_player.qp import QPStatus
from rlgl_world.cli.sim import main
from rlgl_world.core.engine import World, run_game
from rlgl_world.core.referee import Status, VerdictKind
from rlgl_world.core.scenario import Scenario
from rlgl_world.core.scenario_file import load_scenario
from rlgl_world.core.summary import StateBarriers, format_summary, summarize

SHORT_GAME = Path(__file__).parent / 'data' / 'short_game.yaml'

SHORT = dict(n_robots=6, duration=20.0)


@pytest.fixture(scope='module')
def short_game():
    return run_game(Scenario(**SHORT))


def test_short_game_deterministic(short_game):
    again = run_game(Scenario(**SHORT))
    for name in (
        'positions',
        'velocities',
        'status',
        'u',
        'u_nominal',
        'mode',
        'qp_status',
        'qp_iterations',
        'light',
        'phase',
        'h',
    ):
        a, b = getattr(short_game, name), getattr(again, name)
        assert a.tobytes() == b.tobytes(), name
    assert [(v.robot_id, v.kind, v.step) for v in short_game.verdicts] == [
        (v.robot_id, v.kind, v.step) for v in again.verdicts
    ]


def test_short_game_hard_constraints_when_solved():
    violations = []
    g = run_game(
        Scenario(**SHORT), on_act=lambda step, rid, r: violations.append(r.qp.max_violation)
    )
    solved = g.qp_status == QPStatus.SOLVED
    assert (
        solved.sum() > 0.9 * (g.qp_status >= 0).sum()
        and len(violations) == (g.qp_status >= 0).sum()
    )
    assert max(violations) <= 1e-5
    acted = g.qp_status >= 0
    U = np.array([r.accel_limit for r in g.scenario.robots()])
    assert np.all(np.abs(g.u[acted]) <= np.broadcast_to(U, acted.shape)[acted][:, None])
    # This game is chosen so that every QP is solved; then the certificates must hold on
    # every sample (sampled-data slack 1e-3).
    assert np.all(g.qp_status[g.qp_status >= 0] == QPStatus.SOLVED)
    assert np.nanmin(g.h) >= -1e-3
    assert np.all(g.positions[-1, :, 1] > g.positions[0, :, 1] + 1.0)  # robots moved forward


@pytest.fixture(scope='module')
def refereed_game():
    """tests/data/short_game.yaml: 8 robots on a 16 m field, seed 1; the referee eliminates
    one robot and five finish."""
    return run_game(load_scenario(str(SHORT_GAME)))


def test_verdicts_follow_the_states(refereed_game):
    """Every status change of the trajectory is one verdict at that step, for the reason the
    rule gives; eliminated robots are frozen from then on; finished ones stay finished."""
    g = refereed_game
    sc = g.scenario
    assert [(v.robot_id, v.t) for v in g.verdicts if v.kind == VerdictKind.ELIMINATED] == [
        (7, 7.0)
    ]
    assert len([v for v in g.verdicts if v.kind == VerdictKind.FINISHED]) == 5
    changes = {
        (int(g.ids[i]), int(s)) for s, i in np.argwhere(g.status[1:] != g.status[:-1]) + [1, 0]
    }
    assert changes == {(v.robot_id, v.step) for v in g.verdicts}
    index = {int(rid): i for i, rid in enumerate(g.ids)}
    for v in g.verdicts:
        i, s = index[v.robot_id], v.step
        assert g.status[s - 1, i] == Status.PLAYING and v.t == pytest.approx(s * sc.dt, abs=1e-12)
        if v.kind == VerdictKind.ELIMINATED:
            assert not sc.schedule.phase_at(v.t).green and v.speed > sc.speed_tol
            assert np.all(g.status[s:, i] == Status.ELIMINATED)
            assert np.all(g.positions[s:, i] == g.positions[s, i]) and np.all(
                g.velocities[s:, i] == 0
            )
        else:
            assert g.positions[s, i, 1] >= sc.finish_y > g.positions[s - 1, i, 1]
            assert np.all(g.status[s:, i] == Status.FINISHED)
    # nobody still playing moves at a red sample
    red = ~np.array([sc.schedule.phase_at(t).green for t in g.t])
    speed = np.linalg.norm(g.velocities, axis=2)
    assert not ((g.status == Status.PLAYING) & (speed > sc.speed_tol) & red[:, None]).any()


def test_world_integrates_freezes_and_faults():
    sc = Scenario(n_robots=2, start_positions=[[1.0, 1.0], [3.0, 1.0]], duration=10.0)
    w = World(sc)
    U = w.accel_limits
    for _ in range(100):
        w.step(np.array([[0.0, U[0]], [0.0, U[1]]]))
    assert w.t == pytest.approx(1.0) and np.all(w.velocities[:, 1] > 0)
    # commands outside the box are clipped to +-U_i by the world
    w2, w3 = World(sc), World(sc)
    w2.step(np.array([[5.0, -5.0], [5.0, 5.0]]))
    w3.step(np.array([[U[0], -U[0]], [U[1], U[1]]]))
    np.testing.assert_array_equal(w2.velocities, w3.velocities)
    v = w.step(np.zeros((2, 2)), faulted={2: 'no command in 10 s'})
    assert [(x.robot_id, x.kind, x.reason) for x in v] == [
        (2, VerdictKind.FAULT, 'no command in 10 s: maximum braking from now on')
    ]
    assert w.status[1] == Status.FAULT  # visible to every player in the next state
    # robot 2 got maximum braking -U sign(v): it slowed more than robot 1
    assert w.velocities[1, 1] < w.velocities[0, 1]
    # the fault sticks: later steps brake robot 2 whatever it commands, with no new verdict
    v_before = w.velocities[1, 1]
    assert w.step(np.array([[0.0, U[0]], [0.0, U[1]]])) == []
    assert w.velocities[1, 1] < v_before
    while w.t < 7.0 - 1e-9:
        w.step(np.array([[0.0, U[0]], [0.0, 0.0]]))
    assert w.status[0] == Status.ELIMINATED and np.all(w.velocities[0] == 0)
    p0 = w.positions[0].copy()
    w.step(np.ones((2, 2)))
    np.testing.assert_array_equal(w.positions[0], p0)  # frozen obstacle


def test_eliminated_robot_is_an_obstacle_for_others(monkeypatch):
    """Wiring: once the referee eliminates robot 2, it stops acting, is frozen, and robot
    1 sees it as an obstacle (h4 appears, h2 disappears)."""
    from rlgl_world.core import referee as R

    orig = R.Referee.judge

    def judge(self, step, t, ids, positions, velocities, status):
        out = orig(self, step, t, ids, positions, velocities, status)
        if step == 300:
            status[1] = Status.ELIMINATED
            out.append(R.Verdict(2, VerdictKind.ELIMINATED, t, step, 0.0, 'test'))
        return out

    monkeypatch.setattr(R.Referee, 'judge', judge)
    sc = Scenario(n_robots=2, start_positions=[[2.5, 1.0], [2.9, 2.0]], duration=6.0)
    g = run_game(sc)
    assert np.isfinite(g.h[299, 0, 2]) and np.isinf(g.h[299, 0, 5])
    assert np.isinf(g.h[300, 0, 2]) and np.isfinite(g.h[300, 0, 5])
    assert np.all(g.qp_status[300:, 1] == -1) and np.all(g.qp_status[300:-1, 0] >= 0)
    assert np.all(g.positions[300:, 1] == g.positions[300, 1])
    assert np.all(g.velocities[300:, 1] == 0)


def test_main_prints_the_games_summary(capsys):
    """`./rlgl sim` prints the summary of the game it played (core.summary), numbers included."""
    assert main(['--robots', '3', '--duration', '8']) == 0
    printed = capsys.readouterr().out.splitlines()
    game = run_game(Scenario(n_robots=3, duration=8.0))
    assert printed[:-1] == format_summary(summarize(game)).splitlines()
    assert printed[-1].startswith('wall time')
    acts = int((game.qp_status >= 0).sum())
    assert acts == 3 * 800
    assert any(
        line.startswith(
            f'QP outcomes over the 800 integrated states: solved {acts}, relaxed 0, infeasible 0'
        )
        for line in printed
    )


def test_main_refuses_bad_input_by_name(capsys):
    assert main(['--robots', '0']) == 2
    assert 'n_robots = 0' in capsys.readouterr().err


@pytest.mark.parametrize('kind', ['faulted', 'dead'])
def test_a_braking_game_keeps_clear_of_a_robot_that_does_not_cooperate(kind, monkeypatch):
    """(B9) in a whole game: robot 2, just ahead of robot 1 in its column, fails at 1 s (the world
    brakes it to a stop) or is eliminated then (frozen at once); robot 1 (braking family) takes
    the whole constraint. It closes to within 5 cm of the collision distance and stays outside
    it: h4 >= 0, no overlap, every QP solved. (The paper family's robot 1 drives into the faulted
    robot 2 here.)"""
    from rlgl_world.core import referee as R

    if kind == 'dead':
        judge = R.Referee.judge

        def eliminate_at_100(self, step, t, ids, positions, velocities, status):
            out = judge(self, step, t, ids, positions, velocities, status)
            if step == 100:
                status[1] = Status.ELIMINATED
                out.append(R.Verdict(2, VerdictKind.ELIMINATED, t, step, 0.0, 'test'))
            return out

        monkeypatch.setattr(R.Referee, 'judge', eliminate_at_100)
    sc = Scenario(
        n_robots=2, start_positions=[[2.5, 1.0], [2.5, 2.0]], duration=8.0, barrier='braking'
    )
    g = run_game(sc, faults={100: {2: 'test fault'}} if kind == 'faulted' else None)
    status = Status.FAULT if kind == 'faulted' else Status.ELIMINATED
    verdict = VerdictKind.FAULT if kind == 'faulted' else VerdictKind.ELIMINATED
    assert [(v.robot_id, v.kind, v.step) for v in g.verdicts] == [(2, verdict, 100)]
    assert np.all(g.status[101:, 1] == status)
    distance = np.linalg.norm(g.positions[:, 0] - g.positions[:, 1], axis=1)
    assert sc.collision_distance <= distance.min() < sc.collision_distance + 0.05
    assert np.nanmin(g.h[101:, 0, 5]) >= 0.0 and np.all(np.isinf(g.h[101:-1, 0, 2]))
    assert np.all(g.qp_status[:-1, 0] == QPStatus.SOLVED)
    s = summarize(g)
    assert (s['overlaps'], s['exits'], s['qp']['infeasible'], s['qp']['relaxed']) == (0, 0, 0, 0)
    assert s['min_h']['h4']['value'] >= 0.0


def test_main_plays_the_barrier_family_asked_for(capsys):
    """`./rlgl sim --barrier braking`: the summary is the braking game's, judged by its own
    certificate; a family that does not exist is refused by argparse."""
    import json

    assert main(['--robots', '3', '--duration', '4', '--barrier', 'braking', '--json']) == 0
    s = json.loads(capsys.readouterr().out)
    game = run_game(Scenario(n_robots=3, duration=4.0, barrier='braking'))
    assert s['scenario']['barrier'] == 'braking' and s['scenario']['collision_distance'] == 0.65
    assert s['min_h'] == summarize(game)['min_h']
    with pytest.raises(SystemExit):
        main(['--barrier', 'ecbf'])
    assert "invalid choice: 'ecbf'" in capsys.readouterr().err


@pytest.mark.parametrize('barrier', ['paper', 'braking'])
def test_the_pairs_an_act_reports_are_neighbours_with_their_barrier_values(barrier):
    """Every (id, h) a player reports for the rows in its QP is another robot, once, with the
    pair barrier StateBarriers recomputes from the state (h2 to a robot that acts, h4 to an
    obstacle). The braking family's guard rows once came out as pairs of robot index 0 with
    h = 0."""
    scenario = load_scenario(robots=22, duration=3.0, barrier=barrier)
    acts = []
    game = run_game(scenario, on_act=lambda s, rid, r: acts.append((s, rid, r)))
    ids = [int(rid) for rid in game.ids]
    index = {rid: i for i, rid in enumerate(ids)}
    barriers = StateBarriers(
        scenario,
        ids,
        [r.speed_limit for r in scenario.robots()],
        [r.accel_limit for r in scenario.robots()],
        game.positions,
        game.velocities,
        game.status,
    )
    reported = 0
    for s, rid, result in acts:
        pair_ids = result.pair_ids.tolist()
        assert len(set(pair_ids)) == len(pair_ids) and rid not in pair_ids, (s, rid, pair_ids)
        i = index[rid]
        for j_id, h, obstacle in zip(pair_ids, result.pair_h, result.pair_obstacle, strict=True):
            j = index[j_id]
            expected = (barriers.h4 if obstacle else barriers.h2)[s, i, j]
            assert h == pytest.approx(expected, rel=1e-12, abs=1e-12), (s, rid, j_id)
        reported += len(pair_ids)
    assert reported > 100  # the game brings robots close enough for pair rows to bind


def test_the_engines_wall_time_is_its_steps_as_the_graphs_is(monkeypatch):
    """The real-time factor of the engine and of the node graph are both over the steps: the
    engine's making of its players is not in wall_time, as the graph's making of its nodes is
    not in GameReport.wall."""
    from rlgl_world.core import engine

    class SlowToMake(engine.Player):
        def __init__(self, *args, **kwargs):
            time.sleep(0.25)
            super().__init__(*args, **kwargs)

        def act(self, *args):
            time.sleep(0.02)
            return super().act(*args)

    monkeypatch.setattr(engine, 'Player', SlowToMake)
    start = time.perf_counter()
    game = run_game(load_scenario(robots=2, duration=1.0), max_steps=3)
    assert time.perf_counter() - start >= 0.5 + 0.12  # both players were made, slowly
    assert 0.12 <= game.wall_time < 0.12 + 0.25  # 3 steps of 2 acts of 0.02 s, no making
