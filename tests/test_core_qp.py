"""SafetyQP (OSQP) against an independent exact solver of the same 2-variable QP, the
infeasibility stages, and determinism."""

import itertools
from types import SimpleNamespace

import numpy as np
import osqp
import pytest
from scipy.optimize import linprog

from rlgl_player import qp as qp_module
from rlgl_player.qp import QPStatus, SafetyQP


def exact_qp(un, G, h):
    """min |u - un|^2 s.t. G u <= h by enumerating active sets of size 0, 1, 2 and
    checking the KKT conditions (stationarity by construction, primal feasibility, dual
    multipliers >= 0).  Returns u or None if no KKT point (infeasible)."""
    m = len(h)
    tol = 1e-9
    for size in (0, 1, 2):
        for S in itertools.combinations(range(m), size):
            if size == 0:
                u, lam = un, np.zeros(0)
            else:
                GS = G[list(S)]
                M = GS @ GS.T
                if abs(np.linalg.det(M)) < 1e-12 * max(1.0, np.abs(M).max() ** size):
                    continue
                lam = 2.0 * np.linalg.solve(M, GS @ un - h[list(S)])
                u = un - GS.T @ lam / 2.0
            if np.all(lam >= -tol) and np.all(G @ u <= h + tol * (1 + np.abs(h))):
                return u
    return None


def feasibility_margin(G, h):
    """max t s.t. G_n u <= h_n - t over u (rows normalised): how robustly feasible."""
    n = np.linalg.norm(G, axis=1)
    Gn, hn = G / n[:, None], h / n
    res = linprog(
        [0, 0, -1],
        A_ub=np.hstack([Gn, np.ones((len(hn), 1))]),
        b_ub=hn,
        bounds=[(None, None)] * 3,
        method='highs',
    )
    return -res.fun if res.status == 0 else -np.inf


def random_instance(rng, U, k):
    c = rng.uniform(-U, U, 2)
    scale = 10 ** rng.uniform(-1, 1.5, k)
    a = rng.normal(size=(k, 2)) * scale[:, None]
    b = a @ c + rng.normal(0, 0.15, k) * np.linalg.norm(a, axis=1)
    un = rng.uniform(-1.5 * U, 1.5 * U, 2)
    return un, a, b


@pytest.mark.parametrize('shortcut', [False, True])
def test_osqp_matches_exact_solver_on_random_instances(shortcut):
    rng = np.random.default_rng(2024)
    n_feasible = n_infeasible = 0
    worst = 0.0
    for trial in range(1500):
        if trial % 50 == 0:  # one persistent solver for 50 consecutive problems
            U = rng.uniform(0.2, 0.5)
            R = int(rng.integers(4, 12))
            qp = SafetyQP(U, R, shortcut_nominal=shortcut)
        k = int(rng.integers(1, R + 1))
        un, a, b = random_instance(rng, U, k)
        res = qp.solve(un, a, b)
        G = np.vstack([a, np.eye(2), -np.eye(2)])
        h = np.concatenate([b, [U] * 4])
        u_ex = exact_qp(un, G, h)
        assert np.all(np.abs(res.u) <= U)  # the box is always met exactly
        if u_ex is not None:
            n_feasible += 1
            if res.status == QPStatus.SOLVED:
                err = np.abs(res.u - u_ex).max()
                worst = max(worst, err)
                assert err < 1e-4, (trial, res, u_ex)
            else:
                # allowed only for an (almost) empty feasible set
                assert feasibility_margin(G, h) < 1e-4, (trial, res)
        else:
            n_infeasible += 1
            assert res.status in (QPStatus.RELAXED, QPStatus.INFEASIBLE), (trial, res)
            assert res.max_violation > 0
    assert n_feasible > 600 and n_infeasible > 200, (n_feasible, n_infeasible)
    print(f'feasible {n_feasible}, infeasible {n_infeasible}, worst |u - u_exact| {worst:.2e}')


def test_stage_two_relaxes_velocity_rows_only():
    U = 0.4
    qp = SafetyQP(U, 6)
    # velocity rows contradict each other on u_x (u_x <= -0.2 and u_x >= 0.1); the
    # playground row u_y <= -0.1 and the collision row u_y >= -0.1 are active against
    # the nominal u_y = 0.4, so softening them would pay
    A = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [0.0, -1.0], [0.0, 0.0]])
    b = np.array([0.3, -0.1, -0.2, -0.1, 0.1, np.inf])
    r = qp.solve([0.0, 0.4], A, b)
    assert r.status == QPStatus.RELAXED and r.applied == 'velocity_relaxed' and r.stage == 2
    viol = A[:5] @ r.u - b[:5]
    assert viol[[0, 1, 4]].max() <= 1e-6  # hard rows held
    assert r.slack[0] > 0.01  # the velocity group took the slack


def test_stage_three_minimises_collision_violation():
    """Collision rows alone infeasible in the box: the soft stage's worst collision
    violation must be (nearly) the least the box allows (an LP)."""
    rng = np.random.default_rng(5)
    for _ in range(30):
        U = rng.uniform(0.2, 0.5)
        qp = SafetyQP(U, 8)
        # 4 collision rows that push in different directions more than the box allows
        ang = rng.uniform(0, 2 * np.pi, 4)
        a = np.stack([np.cos(ang), np.sin(ang)], 1) * rng.uniform(0.5, 3, (4, 1))
        b = -rng.uniform(0.3, 1.0, 4) * np.linalg.norm(a, axis=1)
        A = np.vstack([[1e-3, 0], [0, 1e-3], [0, 0], [0, 0], a])
        B = np.concatenate([[10, 10, np.inf, np.inf], b])
        r = qp.solve(rng.uniform(-U, U, 2), A, B)
        an = a / np.linalg.norm(a, axis=1)[:, None]
        bn = b / np.linalg.norm(a, axis=1)
        lp = linprog(
            [0, 0, 1],
            A_ub=np.hstack([an, -np.ones((4, 1))]),
            b_ub=bn,
            bounds=[(-U, U), (-U, U), (0, None)],
            method='highs',
        )
        assert r.status == QPStatus.INFEASIBLE and r.applied == 'soft'
        assert r.slack[2] <= lp.fun + 1e-4, (r.slack, lp.fun)


def test_fallback_applied_when_osqp_fails(monkeypatch):
    qp = SafetyQP(0.3, 5, settings=dict(max_iter=1, check_termination=1, polishing=False))
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]])
    b = np.array([-0.2, -0.25, np.inf, np.inf, -0.5])
    r = qp.solve([0.3, 0.3], A, b, fallback_u=[-0.3, -0.3])
    assert r.status == QPStatus.INFEASIBLE and r.applied == 'fallback' and r.stage == 4
    np.testing.assert_array_equal(r.u, [-0.3, -0.3])


def test_same_inputs_bit_identical_outputs():
    rng = np.random.default_rng(11)
    seq = [random_instance(rng, 0.35, 8) for _ in range(300)]
    outs = []
    for _ in range(2):
        qp = SafetyQP(0.35, 10, shortcut_nominal=False)
        outs.append([qp.solve(un, a, b) for un, a, b in seq])
    for r1, r2 in zip(*outs):
        assert r1.u.tobytes() == r2.u.tobytes()
        assert (r1.status, r1.iterations, r1.stage_status) == (
            r2.status,
            r2.iterations,
            r2.stage_status,
        )


def test_unused_rows_and_row_limit():
    qp = SafetyQP(0.3, 6)
    r = qp.solve([0.1, 0.1], np.zeros((0, 2)), np.zeros(0))
    assert r.status == QPStatus.SOLVED and r.n_rows == 0
    np.testing.assert_allclose(r.u, [0.1, 0.1])
    with pytest.raises(ValueError, match='sized for 6'):
        qp.solve([0, 0], np.zeros((7, 2)), np.zeros(7))


CONVERGED = {int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)}


def test_an_unconverged_osqp_answer_is_never_applied():
    """With too few ADMM iterations OSQP stops with 'maximum iterations reached': such an
    iterate must not be applied, in any stage (stage 3 has no hard row to check it against,
    so only the solver status can reject it); the fallback takes over instead."""
    rng = np.random.default_rng(7)
    applied = {}
    for trial in range(400):
        U = rng.uniform(0.2, 0.5)
        max_iter = (20, 50, 100, 200)[trial % 4]
        qp = SafetyQP(
            U, 8, settings=dict(max_iter=max_iter, check_termination=1), shortcut_nominal=False
        )
        un, a, b = random_instance(rng, U, 6)
        r = qp.solve(un, a, b, fallback_u=[0.0, 0.0])
        applied[r.applied] = applied.get(r.applied, 0) + 1
        if r.applied == 'fallback':
            assert not CONVERGED & set(r.stage_status)
        else:
            assert r.stage_status[-1] in CONVERGED, r
    assert applied.get('fallback', 0) > 10 and applied.get('soft', 0) > 10, applied


class GivingUpOnStageThree:
    """An OSQP extension solver whose third solve reports 'maximum iterations reached'."""

    def __init__(self, solver):
        self._solver = solver
        self.solves = 0

    def __getattr__(self, name):
        return getattr(self._solver, name)

    def solve(self):
        self.solves += 1
        return self._solver.solve()

    @property
    def info(self):
        info = self._solver.info
        if self.solves < 3:
            return info
        return SimpleNamespace(
            iter=info.iter, status_val=int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
        )


def test_stage_three_rejects_a_max_iter_answer(monkeypatch):
    """The soft stage's answer is taken only when OSQP says it converged."""
    qp = SafetyQP(0.3, 5)
    layout = qp._layout(1)  # the OSQP problem with room for the one collision row below
    solver = GivingUpOnStageThree(layout.solver)
    monkeypatch.setattr(layout, 'solver', solver)
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [-1.0, 0.0]])
    b = np.array([-0.2, 0.3, np.inf, np.inf, -0.2])  # u_x <= -0.2 and u_x >= 0.2
    r = qp.solve([0.1, 0.1], A, b, fallback_u=[-0.3, -0.3])
    assert solver.solves == 3
    assert r.applied == 'fallback' and r.stage == 4 and r.status == QPStatus.INFEASIBLE
    np.testing.assert_array_equal(r.u, [-0.3, -0.3])


class PublicOSQP:
    """The calls SafetyQP makes on OSQP's extension solver, made through osqp.OSQP's public
    methods instead (what the direct calls stand in for)."""

    def __init__(self, solver: osqp.OSQP):
        self._solver = solver
        self._results = None

    def update_data_vec(self, q, lower, upper):
        given = {'q': q, 'l': lower, 'u': upper}
        self._solver.update(**{k: v for k, v in given.items() if v is not None})

    def update_data_mat(self, P_x, P_i, A_x, A_i):
        self._solver.update(Ax=A_x)

    def warm_start(self, x, y):
        self._solver.warm_start(x=x, y=y)

    def solve(self):
        self._results = self._solver.solve(raise_error=False)

    @property
    def info(self):
        return self._results.info

    @property
    def solution(self):
        return self._results


def test_direct_osqp_calls_give_the_public_api_answers(monkeypatch):
    """SafetyQP calls OSQP's extension solver directly (qp._Layout); the same sequence of
    problems through osqp.OSQP's public update/warm_start/solve gives the same answers, bit
    for bit (warm starts carried from problem to problem included)."""
    rng = np.random.default_rng(5)
    seq = [random_instance(rng, 0.35, 8) for _ in range(300)]
    direct = SafetyQP(0.35, 10, shortcut_nominal=False)
    answers = [direct.solve(un, a, b) for un, a, b in seq]

    class PublicLayout(qp_module._Layout):
        def __init__(self, *args):
            super().__init__(*args)
            self.solver = PublicOSQP(self.osqp)
            made.append(self)

    made = []
    monkeypatch.setattr(qp_module, '_Layout', PublicLayout)
    public = SafetyQP(0.35, 10, shortcut_nominal=False)
    for (un, a, b), r in zip(seq, answers, strict=True):
        p = public.solve(un, a, b)
        assert p.u.tobytes() == r.u.tobytes()
        assert (p.status, p.iterations, p.stage_status) == (r.status, r.iterations, r.stage_status)
    assert len(made) >= 2  # more than one layout was used


def test_solvers_sharing_a_problem_pattern_answer_as_if_alone(monkeypatch):
    """Every solver of one size is set up from one shared, read-only pattern (qp._pattern):
    players with different accel limits, solving in turn, get the answers each gets from a
    pattern of its own, bit for bit, warm starts included; and nothing, not even osqp's public
    update of a solver's matrix, changes the shared pattern."""
    rng = np.random.default_rng(11)
    limits = (0.25, 0.35, 0.5)
    problems = {U: [random_instance(rng, U, 6) for _ in range(60)] for U in limits}

    with monkeypatch.context() as patched:  # each solver from a pattern made for it alone
        patched.setattr(qp_module, '_pattern', qp_module._pattern.__wrapped__)
        alone = {}
        for U in limits:
            solver = SafetyQP(U, 8, shortcut_nominal=False)
            alone[U] = [solver.solve(un, a, b) for un, a, b in problems[U]]
    together = {U: SafetyQP(U, 8, shortcut_nominal=False) for U in limits}
    for k in range(60):
        for U, solver in together.items():
            un, a, b = problems[U][k]
            r, expected = solver.solve(un, a, b), alone[U][k]
            assert r.u.tobytes() == expected.u.tobytes()
            assert (r.status, r.iterations) == (expected.status, expected.iterations)
    caps = set().union(*(solver._layouts for solver in together.values()))
    assert len(caps) >= 2
    for cap in caps:
        shared = qp_module._pattern(cap, qp_module.DEFAULT_WEIGHTS)[1]
        data = shared.data
        layout = together[0.25]._layouts.get(cap) or qp_module._Layout(
            cap, 0.25, qp_module.DEFAULT_WEIGHTS, dict(qp_module.DEFAULT_SETTINGS)
        )
        layout.osqp.update(Ax=np.full_like(layout.A_data, 0.5))  # osqp's own public update
        fresh = qp_module._pattern.__wrapped__(cap, qp_module.DEFAULT_WEIGHTS)[1]
        assert shared.data is data and not data.flags.writeable
        assert np.array_equal(data, fresh.data)


# ------------------------------------------------------------------ policy 'minimax' (braking)
def test_exact_2d_solver_against_the_kkt_enumeration():
    """qp.exact_qp (the braking family's exact stage) against this file's independent KKT
    solver: the same optimum, and None exactly when the problem is empty; nearly parallel rows
    (where OSQP's polishing fails) included."""
    from rlgl_player.qp import exact_qp as solver

    rng = np.random.default_rng(5)
    n_none = 0
    for trial in range(600):
        U = rng.uniform(0.2, 0.5)
        un, a, b = random_instance(rng, U, int(rng.integers(1, 8)))
        if trial % 4 == 0:  # a nearly parallel twin of row 0
            a = np.vstack([a, a[0] * (1 + 1e-6)])
            b = np.append(b, b[0] * (1 + 1e-6) - 1e-7)
        n = np.linalg.norm(a, axis=1)
        an, bn = a / n[:, None], b / n
        u = solver(un, an, bn, U)
        G = np.vstack([an, np.eye(2), -np.eye(2)])
        h = np.concatenate([bn, [U] * 4])
        u_ref = exact_qp(un, G, h)
        if u is None:
            n_none += 1
            assert u_ref is None or feasibility_margin(G, h) < 1e-8, trial
            continue
        assert np.all(np.abs(u) <= U) and np.all(an @ u - bn <= 1e-9)
        if u_ref is not None:
            assert np.sum((u - un) ** 2) <= np.sum((u_ref - un) ** 2) + 1e-9, trial
    assert 50 < n_none < 550, n_none


def test_minimax_violation_is_the_least_largest_violation():
    """qp.minimax_violation against a fine grid search of the box."""
    from rlgl_player.qp import minimax_violation

    rng = np.random.default_rng(3)
    g = np.linspace(-1, 1, 401)
    for _ in range(20):
        U = rng.uniform(0.2, 0.5)
        a = rng.normal(size=(5, 2))
        a /= np.linalg.norm(a, axis=1)[:, None]
        b = rng.normal(-0.3, 0.3, 5)
        t = minimax_violation(a, b, U)
        X, Y = np.meshgrid(U * g, U * g)
        grid = np.stack([X.ravel(), Y.ravel()], 1)
        best = max(float((grid @ a.T - b).max(axis=1).min()), 0.0)
        assert best - 2 * U / 400 * np.sqrt(2) <= t <= best + 1e-9


def test_policy_minimax_stages():
    """Policy 'minimax': stage 1 hard; an OSQP answer that fails the check is replaced by the
    exact optimum (SOLVED, 'exact'); velocity rows alone in conflict -> RELAXED; walls and
    collision rows infeasible together in the box -> INFEASIBLE 'minimax', whose largest violation
    of those rows is the least the box allows (t*) while the velocity rows stay soft."""
    from rlgl_player.qp import exact_qp as solver
    from rlgl_player.qp import minimax_violation

    with pytest.raises(ValueError, match="policy = 'hard'"):
        SafetyQP(0.3, 5, policy='hard')
    U = 0.4
    # exact: OSQP given a single iteration fails stage 1 of a feasible problem
    qp = SafetyQP(U, 6, settings=dict(max_iter=1, check_termination=1), policy='minimax')
    A = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0], [0.0, 0.0]])
    b = np.array([0.3, 0.2, np.inf, np.inf, 0.1, np.inf])
    r = qp.solve([0.4, 0.4], A, b)
    n = np.linalg.norm(A[[0, 1, 4]], axis=1)
    u_ex = solver([0.4, 0.4], A[[0, 1, 4]] / n[:, None], b[[0, 1, 4]] / n, U)
    assert (r.status, r.applied, r.stage) == (QPStatus.SOLVED, 'exact', 1)
    np.testing.assert_array_equal(r.u, u_ex)
    # relaxed: the rows of test_stage_two_relaxes_velocity_rows_only
    qp = SafetyQP(U, 6, policy='minimax')
    A = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [-1.0, 0.0], [0.0, -1.0], [0.0, 0.0]])
    b = np.array([0.3, -0.1, -0.2, -0.1, 0.1, np.inf])
    r = qp.solve([0.0, 0.4], A, b)
    assert (r.status, r.applied) == (QPStatus.RELAXED, 'velocity_relaxed')
    # minimax: collision rows that the box cannot meet together
    rng = np.random.default_rng(5)
    for _ in range(30):
        qp = SafetyQP(U, 8, policy='minimax')
        ang = rng.uniform(0, 2 * np.pi, 4)
        a = np.stack([np.cos(ang), np.sin(ang)], 1) * rng.uniform(0.5, 3, (4, 1))
        bb = -rng.uniform(0.3, 1.0, 4) * np.linalg.norm(a, axis=1)
        A = np.vstack([[1e-3, 0], [0, 1e-3], [1.0, 0.0], [0, 0], a])
        B = np.concatenate([[10, 10, -0.35, np.inf], bb])
        r = qp.solve(rng.uniform(-U, U, 2), A, B)
        an = a / np.linalg.norm(a, axis=1)[:, None]
        bn = bb / np.linalg.norm(a, axis=1)
        t = minimax_violation(np.vstack([[1, 0], [0, 1], an]), np.concatenate([[1e4, 1e4], bn]), U)
        assert r.status == QPStatus.INFEASIBLE and r.applied == 'minimax' and r.stage == 3
        assert (an @ r.u - bn).max() <= t + 1e-5
