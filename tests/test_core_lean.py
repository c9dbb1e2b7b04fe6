"""The lean per-player step gives the same rows and the same QP answers as the step it replaced
(tests/legacy/, frozen), act for act, on the states of recorded games.

Bit for bit, except where OSQP is called: the lean step's OSQP problem holds only the rows kept
(qp.SafetyQP), the old one a row for every robot, the unused ones zero. The same problem then
takes another factorisation order (and the old one's warm start carried the duals of rows no
longer in use: a likely cause, not checked), so OSQP's answer agrees to its tolerance (eps 1e-5;
measured on these games: at most 3.8e-6, with the same status and stage every time) and its
iteration count may differ."""

import numpy as np
import pytest
from legacy import controller as legacy
from legacy import qp as legacy_qp
from test_core_engine import SHORT_GAME

from rlgl_player import qp as lean_qp
from rlgl_player.controller import Crowd, Player
from rlgl_world.core.engine import run_game
from rlgl_world.core.referee import Status
from rlgl_world.core.scenario import Scenario
from rlgl_world.core.scenario_file import load_scenario

OSQP_TOLERANCE = 1e-5  # qp.DEFAULT_SETTINGS eps_abs


def capture_rows(monkeypatch):
    """The rows each step hands to its QP after the redundancy filter, by slot:
    {'lean': [...], 'legacy': [...]}, one {slot: (a_x, a_y, b)} per solve."""
    seen = {'lean': [], 'legacy': []}
    lean_solve = lean_qp.SafetyQP.solve_prepared
    legacy_solve = legacy_qp.SafetyQP.solve

    def lean(self, u_nominal, u_c, n, k, worst, fallback_u=None):
        result = lean_solve(self, u_nominal, u_c, n, k, worst, fallback_u)
        r = self.rows
        kept = r.kept[:n]  # as this solve left them
        seen['lean'].append(
            dict(
                zip(r.slots[:n][kept].tolist(), zip(r.ax[:n][kept], r.ay[:n][kept], r.b[:n][kept]))
            )
        )
        return result

    def old(self, u_nominal, A, b, fallback_u=None):
        A, b = np.asarray(A, float), np.asarray(b, float)
        keep = ~legacy_qp.redundant_over_box(A, b, self.U) & ~np.isnan(b)
        seen['legacy'].append({int(r): (A[r, 0], A[r, 1], b[r]) for r in np.flatnonzero(keep)})
        return legacy_solve(self, u_nominal, A, b, fallback_u)

    monkeypatch.setattr(lean_qp.SafetyQP, 'solve_prepared', lean)
    monkeypatch.setattr(legacy_qp.SafetyQP, 'solve', old)
    return seen


def replay_both(game, monkeypatch):
    """Feed every recorded state to a lean and a legacy player per robot; compare each act."""
    seen = capture_rows(monkeypatch)
    sc = game.scenario
    params = sc.player_params()
    lean_players = [Player(p, sc.schedule) for p in params]
    old_players = [legacy.Player(p, sc.schedule) for p in params]
    accel = np.array([p.accel_limit for p in params])
    n = len(game.ids)
    acts = osqp_calls = 0
    for s in range(game.n_steps):
        P, V, st = game.positions[s], game.velocities[s], game.status[s]
        crowd = Crowd.of(
            game.ids, P, V, accel, obstacle=st == Status.ELIMINATED, finished=st == Status.FINISHED
        )
        for i in np.flatnonzero(st != Status.ELIMINATED):
            o = np.array([j for j in range(n) if j != i], dtype=int)
            neighbours = legacy.Neighbours(
                game.ids[o],
                P[o],
                V[o],
                accel[o],
                st[o] == Status.ELIMINATED,
                st[o] == Status.FINISHED,
            )
            new = lean_players[i].act(game.t[s], crowd, i)
            old = old_players[i].act(
                game.t[s], P[i], V[i], bool(st[i] == Status.FINISHED), neighbours
            )
            where = (s, int(game.ids[i]))
            assert seen['lean'][-1] == seen['legacy'][-1], where
            if old.qp.applied == 'nominal':
                assert new.u.tobytes() == old.u.tobytes(), where
            else:
                assert np.abs(new.u - old.u).max() <= OSQP_TOLERANCE, where
            assert new.u_nominal.tobytes() == old.u_nominal.tobytes(), where
            assert (new.mode, new.phase_k, new.green, new.t_hat) == (
                old.mode,
                old.phase_k,
                old.green,
                old.t_hat,
            )
            assert (
                new.qp.status,
                new.qp.applied,
                new.qp.stage,
                new.qp.n_rows,
                new.qp.stage_status,
            ) == (
                old.qp.status,
                old.qp.applied,
                old.qp.stage,
                old.qp.n_rows,
                old.qp.stage_status,
            ), where
            if old.qp.applied == 'nominal':
                assert new.qp.iterations == old.qp.iterations == 0, where
            assert new.h1 == tuple(old.h1) and new.h3 == tuple(old.h3), where
            assert (new.h2_min, new.h4_min) == (old.h2_min, old.h4_min), where
            # the lean step reports the pairs of the rows in its QP, the old one every neighbour
            slot_of = {int(rid): k for k, rid in enumerate(old.pair_ids)}
            in_qp = [slot_of[int(rid)] for rid in new.pair_ids]
            assert new.pair_h.tolist() == old.pair_h[in_qp].tolist(), where
            assert new.pair_obstacle.tolist() == old.pair_obstacle[in_qp].tolist(), where
            assert sorted(4 + k for k in in_qp) == sorted(r for r in seen['lean'][-1] if r >= 4), (
                where
            )
            acts += 1
            osqp_calls += new.qp.applied != 'nominal'
    return acts, osqp_calls


def test_short_game_act_for_act(monkeypatch):
    """8 robots with an elimination and finishes (tests/data/short_game.yaml)."""
    acts, osqp_calls = replay_both(run_game(load_scenario(str(SHORT_GAME))), monkeypatch)
    assert acts > 15000 and osqp_calls > 100


def test_paper_game_opening_act_for_act(monkeypatch):
    """The paper's 22 robots for their first 12 s: the crowd at the start and the first red."""
    acts, osqp_calls = replay_both(run_game(Scenario(duration=12.0)), monkeypatch)
    assert acts == 22 * 1200 and osqp_calls > 100


@pytest.mark.parametrize('policy', ['brake'])
def test_finished_policy_brake_act_for_act(monkeypatch, policy):
    """Finished robots braking at the line (the crowd there meets infeasible QPs)."""
    scenario = load_scenario(str(SHORT_GAME))
    from dataclasses import replace

    acts, osqp_calls = replay_both(
        run_game(replace(scenario, finished_policy=policy)), monkeypatch
    )
    assert osqp_calls > 100
