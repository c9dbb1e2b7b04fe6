"""The braking barrier family (rlgl_player.braking, docs/braking_barrier.md), in the style of the
paper family's tests: the braking distance against integration, derivatives against numerical
ones along the TRUE dynamics, every robust bound on the safe side for every kappa in range, full
braking meeting every row at once, the zero set reached only where a stop is still possible
within U_i, the split computed identically by both robots, the sampled-data layer over exact ZOH
steps, and the infeasibility policy. The tags (B..) are the document's."""

import math

import numpy as np
import pytest
import references as ref
from hypothesis import assume, example, given
from hypothesis import strategies as st

from rlgl_player import braking
from rlgl_player.barriers import velocity_rows
from rlgl_player.controller import Crowd
from rlgl_player.params import GameConstants
from rlgl_player.qp import RowBuffers
from rlgl_world.core.dynamics import zoh_step

GAME = GameConstants(barrier='braking')
KL, KU, DT = GAME.kappa_low, GAME.kappa_up, GAME.dt
LX, LY, R0, G = GAME.width, GAME.length, GAME.radius, GAME.gamma_collision
DS = GAME.collision_distance
BETA, THETA, BAND = braking.BETA, braking.THETA, braking.GUARD_BAND
SD = braking.sampled_data(DT, KL, KU)
COOP, DEAD, FAULTED = braking.COOPERATING, braking.DEAD, braking.FAULTED

fl = st.floats
vel = st.tuples(fl(-2, 2), fl(-2, 2)).map(np.array)
acc = fl(0.2, 0.5)
frac = st.tuples(fl(-1, 1), fl(-1, 1)).map(np.array)  # an input as a fraction of U
kap = fl(KL, KU)
unit = fl(0, 2 * math.pi).map(lambda a: np.array([math.cos(a), math.sin(a)]))
near = st.tuples(fl(0.05, 2.5), fl(0, 2 * math.pi)).map(
    lambda t: t[0] * np.array([math.cos(t[1]), math.sin(t[1])])
)
away0 = st.tuples(fl(0.02, 2), st.sampled_from([-1.0, 1.0])).map(lambda t: t[0] * t[1])
vel_away0 = st.tuples(away0, away0).map(np.array)  # components away from 0, where D'' is smooth


# ---------------------------------------------------------------------- helpers, restated
def travel_bound(e, v, U):
    """B_k(e, v) = sum_m |e_m| D_k(sign(e_m) v_m), from the scalar D."""
    return sum(
        abs(e[m]) * braking.braking_distance((1.0 if e[m] > 0 else -1.0) * v[m], U, KL, BETA)
        for m in range(2)
    )


def h_e(pi, vi, Ui, pj, vj, Uj, e):
    return braking.pair_barrier_e(*pi, *vi, Ui, *pj, *vj, Uj, *e, DS, KL, BETA)


def row(pi, vi, Ui, pj, vj, Uj, i_first=True, kind=COOP):
    """Robot i's pair row: (h, a (2,), b, share, Q, reserve, e (2,), guards (4,))."""
    out = braking.pair_row(
        i_first, *pi, *vi, Ui, *pj, *vj, Uj, kind, DS, G, KL, BETA, THETA,
        SD.r, SD.phi1_up, SD.phi2_low, DT, BAND, braking.DIRECTIONS,
    )  # fmt: skip
    h, ax, ay, b, share, q, reserve, ex, ey, *guards = out
    return h, np.array([ax, ay]), b, share, q, reserve, np.array([ex, ey]), guards


def receding(e, v):
    """P of (B5): sum_m |e_m| max(-z_m, 0), the receding speed along e (continuous time)."""
    z = np.where(e > 0, 1.0, -1.0) * v
    return float(np.sum(np.abs(e) * np.maximum(-z, 0.0)))


def slow_part(e, v, U):
    """The worst true contribution of the approaching axes slower than z_s, which the rows leave
    to the guards (B11): >= -sum |e_m| (z + D'(z) U)."""
    z = np.where(e > 0, 1.0, -1.0) * v
    total = 0.0
    for m in range(2):
        if 0 < z[m] and z[m] * SD.r <= U:
            total -= abs(e[m]) * (z[m] + braking.braking_distance_slope(z[m], U, KL, BETA) * U)
    return total


def exact_full_braking(p0, v0, U, kappa, t):
    """Continuous full braking u_m = -U sign(v_m(t)) of eq:robot, solved exactly per axis: each
    axis decelerates to rest and stays there."""
    p, v = np.array(p0, float), np.zeros(2)
    for m in range(2):
        s, w0 = np.sign(v0[m]), abs(v0[m])
        if w0 == 0.0:
            continue
        t_stop = math.log1p(kappa * w0 / U) / kappa
        tt = min(t, t_stop)
        c = w0 + U / kappa
        p[m] += s * (c * (-math.expm1(-kappa * tt)) / kappa - U * tt / kappa)
        v[m] = s * max(c * math.exp(-kappa * tt) - U / kappa, 0.0) if t < t_stop else 0.0
    return p, v


def stop_times(v0, U, kappa):
    return [math.log1p(kappa * abs(x) / U) / kappa for x in v0 if x != 0.0]


def step(p, v, u, kappa, tau=DT):
    P, V = zoh_step(np.asarray(p, float)[None], np.asarray(v, float)[None], np.asarray(u)[None],
                    np.array([kappa]), tau)  # fmt: skip
    return P[0], V[0]


def crowd_rows(i, ids, P, V, U, dead=None, faulted=None, speed_limit=2.0):
    """Every row robot i builds (braking.step_rows), unfiltered: A (n, 2), b (n,), slots, and the
    step's outputs (h1_x, h1_y, h3_x, h3_y, h2_min, h4_min, n, k, worst, low_x, high_x, low_y,
    high_y, pair_ids, pair_h, pair_is_obstacle)."""
    N = len(ids)
    rows = RowBuffers(4 + N - 1 + 4)
    crowd = Crowd.of(ids, P, V, U, obstacle=dead, faulted=faulted)
    constants = (
        float(U[i]),
        speed_limit,
        LX,
        LY,
        R0,
        DS,
        G,
        G,
        G,
        KL,
        BETA,
        THETA,
        SD.r,
        SD.phi1_up,
        SD.phi2_low,
        DT,
        SD.phi1_low,
        SD.phi2_up,
        BAND,
        braking.GUARD_SLACK,
    )
    out = braking.step_rows(
        i, *crowd.arrays, np.array(constants), braking.DIRECTIONS, 0.0, 0.0, *rows.blocks
    )
    out = out[:9] + out[10:] + rows.pairs(out[9])
    n = out[6]
    A = np.stack([rows.ax[:n], rows.ay[:n]], axis=1)
    return A, rows.b[:n].copy(), rows.slots[:n].copy(), out


# ---------------------------------------------------------------------- (B1), (B2)
@ref.examples(150)
@given(z=fl(0, 3), U=acc, kl=st.sampled_from([0.0, 1e-4, KL, 0.1, KU]))
@example(z=0.0, U=0.2, kl=KL)
def test_braking_distance_is_the_integrated_stop_at_beta_u(z, U, kl):
    """D(z) is the distance z' = -beta U - kappa_low z covers from z to rest (integrated
    independently, tests/references.py); kappa_low = 0 gives z^2 / (2 beta U)."""
    D = braking.braking_distance(z, U, kl, BETA)
    assert D == pytest.approx(ref.full_braking_stop(z, BETA * U, kl)[1], rel=1e-9, abs=1e-15)
    if kl == 0.0:
        assert D == pytest.approx(z * z / (2 * BETA * U), rel=1e-14)
    assert braking.braking_distance(-z, U, kl, BETA) == 0.0


@ref.examples(150)
@given(z=fl(-2, 3), U=acc)
def test_braking_distance_slope_is_its_derivative(z, U):
    """D' against a central difference; within eps of 0, where D'' jumps from 0 to 1/(beta U),
    the difference itself errs by up to eps / (beta U)."""
    eps = 1e-6
    D = braking.braking_distance
    num = (D(z + eps, U, KL, BETA) - D(z - eps, U, KL, BETA)) / (2 * eps)
    atol = eps / (BETA * U) if abs(z) <= eps else 1e-9
    assert braking.braking_distance_slope(z, U, KL, BETA) == pytest.approx(num, rel=1e-6, abs=atol)


@ref.examples(150)
@given(v0=vel, U=acc, kappa=fl(KL, 1.0))
@example(v0=np.array([2.0, -2.0]), U=0.2, kappa=KL)
def test_travel_under_full_braking_bounded_by_D_for_every_kappa(v0, U, kappa):
    """(B2): full braking with any kappa >= kappa_low moves each axis monotonically in the
    direction of v_m, by at most D(|v_m|) (kappa_low, beta U), and never back."""
    T = max(stop_times(v0, U, kappa), default=0.0)
    for t in np.concatenate([np.linspace(0, T, 50), [T + 1.0]]):
        p, _ = exact_full_braking(np.zeros(2), v0, U, kappa, t)
        for m in range(2):
            s = np.sign(v0[m])
            assert s * p[m] >= -1e-12 and (s != 0 or p[m] == 0.0)
            assert s * p[m] <= braking.braking_distance(abs(v0[m]), U, KL, BETA) + 1e-12


# ---------------------------------------------------------------------- (B3), (B4)
def check_pair_hdot(pi, vi, ui, ki, Ui, pj, vj, uj, kj, Uj, e, eps, atol):
    def h_at(tau):
        P, V = zoh_step(np.stack([pi, pj]), np.stack([vi, vj]), np.stack([ui, uj]),
                        np.array([ki, kj]), tau)  # fmt: skip
        return h_e(P[0], V[0], Ui, P[1], V[1], Uj, e)

    num = (h_at(eps) - h_at(-eps)) / (2 * eps)
    hd = braking.pair_hdot((*vi, *ui, ki, Ui), (*vj, *uj, kj, Uj), *e, KL)
    assert hd == pytest.approx(num, rel=1e-6, abs=atol)


@ref.examples(150)
@given(vi=vel_away0, vj=vel_away0, ui=frac, uj=frac, ki=kap, kj=kap, Ui=acc, Uj=acc, e=unit,
       d=st.tuples(fl(-3, 3), fl(-3, 3)).map(np.array))  # fmt: skip
def test_pair_hdot_matches_the_numerical_derivative(vi, vj, ui, uj, ki, kj, Ui, Uj, e, d):
    """h_e' of (B4) (one term per robot, only its own friction) against a central difference
    along the exact ZOH dynamics; velocity components away from 0, where D'' is continuous."""
    pi = np.array([2.0, 10.0])
    check_pair_hdot(pi, vi, Ui * ui, ki, Ui, pi + d, vj, Uj * uj, kj, Uj, e, 1e-5, 1e-7)


@ref.examples(150)
@given(vi=vel, vj=vel, ui=frac, uj=frac, ki=kap, kj=kap, Ui=acc, Uj=acc, e=unit)
@example(vi=np.zeros(2), vj=np.zeros(2), ui=np.ones(2), uj=-np.ones(2), ki=KL, kj=KU, Ui=0.2,
         Uj=0.5, e=np.array([1.0, 0.0]))  # fmt: skip
def test_pair_hdot_matches_the_numerical_derivative_anywhere(vi, vj, ui, uj, ki, kj, Ui, Uj, e):
    """The same at any velocity, rest and sign changes included: h_e is C^1 (D'(0) = 0) but D''
    jumps at 0, where the central difference errs by up to eps |e|_1 sum_k |accel_k| / (beta U_k).
    """
    pi = np.array([2.0, 10.0])
    eps = 1e-6
    atol = 4 * eps * 2 / (BETA * 0.2) + 1e-9
    check_pair_hdot(pi, vi, Ui * ui, ki, Ui, pi + np.array([0.3, 0.8]), vj, Uj * uj, kj, Uj, e,
                    eps, atol)  # fmt: skip


@ref.examples(150)
@given(p=fl(0.4, 4.6), v=fl(-2, 2), u=fl(-1, 1), kappa=kap, U=acc)
def test_wall_hdot_matches_the_numerical_derivative(p, v, u, kappa, U):
    def h_at(tau):
        P, V = step([p, 0.0], [v, 0.0], [U * u, 0.0], kappa, tau)
        out = braking.wall_axis(P[0], V[0], LX, R0, U, G, KL, BETA, THETA, SD.r, BAND)
        return np.array(out[:2])

    eps = 1e-6
    num = (h_at(eps) - h_at(-eps)) / (2 * eps)
    atol = 4 * eps * 2 / (BETA * 0.2) + 1e-9
    hd = np.array(braking.wall_hdot(v, U * u, kappa, U, KL))
    np.testing.assert_allclose(hd, num, rtol=1e-6, atol=atol)


@ref.examples(150)
@given(d=st.tuples(fl(-3, 3), fl(-3, 3)).map(np.array), vi=vel, vj=vel, Ui=acc, Uj=acc)
@example(d=np.array([0.65, 0.0]), vi=np.zeros(2), vj=np.zeros(2), Ui=0.2, Uj=0.2)
def test_a_nonnegative_barrier_means_no_disk_overlap(d, vi, vj, Ui, Uj):
    """H >= 0 implies |p_i - p_j| >= Ds = 2 r0 + margin (the maximiser separates them); the
    walls' h >= 0 keeps the disk centre 1.1 r0 inside."""
    pi = np.array([2.5, 12.0])
    h, *_ = row(pi, vi, Ui, pi + d, vj, Uj)
    if h >= 0:
        assert np.hypot(*d) >= DS > 2 * R0
    q = pi + d
    walls = [braking.wall_axis(q[m], vi[m], (LX, LY)[m], R0, Ui, G, KL, BETA, THETA, SD.r, BAND)
             for m in range(2)]  # fmt: skip
    if all(w[0] >= 0 and w[1] >= 0 for w in walls):
        assert 1.1 * R0 <= q[0] <= LX - 1.1 * R0 and 1.1 * R0 <= q[1] <= LY - 1.1 * R0


# ---------------------------------------------------------------------- (B5)
@ref.examples(200)
@given(e=unit, v=vel, u=frac, U=acc, kappa=fl(KL, 2 * KU))
@example(e=np.array([0.0, 1.0]), v=np.array([0.0, 1.5]), u=np.array([0.0, 1.0]), U=0.2, kappa=KL)
def test_robust_bound_is_safe_for_every_kappa(e, v, u, U, kappa):
    """(B5): the bound P - a^T u - beta c of own_terms (every approaching axis counted, as in
    continuous time: r = inf) is below the TRUE contribution F(u, kappa) for every kappa >=
    kappa_low, so for all of [kappa_low, kappa_up]; equal to it at kappa_low."""
    u = U * u
    ax, ay, c, _, _, _ = braking.own_terms(*e, *v, U, KL, BETA, math.inf, SD.phi1_up,
                                           SD.phi2_low, DT)  # fmt: skip
    bound = receding(e, v) - (ax * u[0] + ay * u[1]) - BETA * c
    F = braking.own_term_true(*e, *v, *u, kappa, U, KL)
    assert bound <= F + 1e-12 * (1 + abs(F))
    assert bound == pytest.approx(braking.own_term_true(*e, *v, *u, KL, U, KL), abs=1e-12)


# ---------------------------------------------------------------------- (B7), (B9)
def onto_row(a, b, u):
    """u moved onto the row's boundary a^T u = b (the hardest input that meets it)."""
    n2 = a @ a
    return u + (b - a @ u) / n2 * a if n2 > 0 else u


@ref.examples(200)
@given(d=near, vi=vel, vj=vel, Ui=acc, Uj=acc, ui=frac, uj=frac, ki=kap, kj=kap,
       boundary=st.booleans())  # fmt: skip
@example(d=np.array([0.0, 0.66]), vi=np.array([0.0, 1.0]), vj=np.array([0.0, -0.3]), Ui=0.2,
         Uj=0.5, ui=np.zeros(2), uj=np.zeros(2), ki=KL, kj=KU, boundary=True)  # fmt: skip
def test_pair_rows_certify_the_pair_for_every_kappa(d, vi, vj, Ui, Uj, ui, uj, ki, kj, boundary):
    """(B7): if robot i meets ITS row and robot j ITS row, each computed on its own side, then
    for every (kappa_i, kappa_j) in range the true h_e' >= min(-gamma h, P_i + P_j + theta rho)
    (plus the slow axes' part, the guards' business): h' >= -gamma h while h >= 0, recovery
    while h < 0. Inputs random in the box, or on the rows' boundaries (the hardest case)."""
    pi = np.array([2.5, 12.0])
    pj = pi + d
    hi, ai, bi, si, qi, rho, e, _ = row(pi, vi, Ui, pj, vj, Uj, i_first=True)
    hj, aj, bj, sj, qj, _, ej, _ = row(pj, vj, Uj, pi, vi, Ui, i_first=False)
    assert (hi, qi) == (hj, qj) and np.array_equal(e, -ej) and si + sj == pytest.approx(1.0)
    us = []
    for a, b, u in ((ai, bi, Ui * ui), (aj, bj, Uj * uj)):
        if a @ a == 0:
            assert b >= -1e-12  # a row without input is met by any input
        elif boundary or a @ u > b:
            u = onto_row(a, b, u)
        us.append(u)
    hd = braking.pair_hdot((*vi, *us[0], ki, Ui), (*vj, *us[1], kj, Uj), *e, KL)
    floor = min(-G * hi, receding(e, vi) + receding(-e, vj) + THETA * rho)
    floor += slow_part(e, vi, Ui) + slow_part(-e, vj, Uj)
    assert hd >= floor - 1e-9 * (1 + abs(floor))
    assert h_e(pi, vi, Ui, pj, vj, Uj, e) == pytest.approx(hi, abs=1e-12)  # H is h_e at e


@ref.examples(150)
@given(d=near, vi=vel, vj=vel, Ui=acc, Uj=acc, ui=frac, ki=kap, kj=kap,
       kind=st.sampled_from([DEAD, FAULTED]))  # fmt: skip
def test_a_partner_that_does_not_cooperate_gives_the_whole_constraint(
    d, vi, vj, Ui, Uj, ui, ki, kj, kind
):
    """(B9): against a dead robot (v_j = 0 whatever is reported) or a faulted one (its reported
    velocity, braked fully by the world: u_j = -U_j sign(v_j)) robot i has share 1, and its row
    alone gives h' >= min(-gamma h, P_i + P_j + theta rho_i) for every kappa."""
    pi = np.array([2.5, 12.0])
    pj = pi + d
    h, a, b, share, _, rho, e, _ = row(pi, vi, Ui, pj, vj, Uj, kind=kind)
    assert share == 1.0
    u = onto_row(a, b, Ui * ui) if a @ a > 0 else Ui * ui
    vj = np.zeros(2) if kind == DEAD else vj
    uj = -Uj * np.sign(vj)
    hd = braking.pair_hdot((*vi, *u, ki, Ui), (*vj, *uj, kj, Uj), *e, KL)
    floor = min(-G * h, receding(e, vi) + receding(-e, vj) + THETA * rho) + slow_part(e, vi, Ui)
    assert hd >= floor - 1e-9 * (1 + abs(floor))
    assert h_e(pi, vi, Ui, pj, vj, Uj, e) == pytest.approx(h, abs=1e-12)


@ref.examples(150)
@given(p=fl(0.0, 5.0), v=fl(-2, 2), U=acc, u=fl(-1, 1), kappa=kap)
@example(p=4.3, v=1.0, U=0.2, u=1.0, kappa=KL)
def test_wall_rows_certify_for_every_kappa(p, v, U, u, kappa):
    """(B8): an input meeting the wall row gives, for the wall approached, true
    h' >= min(-gamma h, theta rho) (axes slower than z_s: the guards'); the other wall's
    h' = |v| >= 0 needs no row."""
    h_lo, h_hi, a, b, _, _ = braking.wall_axis(p, v, LX, R0, U, G, KL, BETA, THETA, SD.r, BAND)
    u = U * u
    if a != 0 and a * u > b:
        u = b / a
    lo, hi = braking.wall_hdot(v, u, kappa, U, KL)
    z = abs(v)
    if z * SD.r <= U:
        assert a == 0
        return
    rho = (1 - BETA) * U * braking.braking_distance_slope(z, U, KL, BETA)
    approached, left = (hi, lo) if v >= 0 else (lo, hi)
    floor = min(-G * (h_hi if v >= 0 else h_lo), THETA * rho)
    assert approached >= floor - 1e-9 * (1 + abs(floor))
    assert left == pytest.approx(abs(v), rel=1e-12)


# ---------------------------------------------------------------------- (B6)
def random_crowd(rng, n):
    N = n + 1
    U = rng.uniform(0.2, 0.5, N)
    P = np.empty((N, 2))
    P[0] = rng.uniform([0.1, 0.1], [LX - 0.1, LY - 0.1])
    P[1:] = P[0] + rng.normal(0, 1.0, (n, 2))
    V = rng.uniform(-2, 2, (N, 2)) * (rng.random((N, 2)) < 0.8)
    V[0] *= rng.choice([1.0, 1e-3])  # sometimes slower than z_s
    ids = rng.permutation(np.arange(1, N + 1))
    dead = np.concatenate([[False], rng.random(n) < 0.25])
    faulted = np.concatenate([[False], (rng.random(n) < 0.25) & ~dead[1:]])
    return ids, P, V, U, dead, faulted


@ref.examples(200)
@given(n=st.integers(1, 8), seed=st.integers(0, 2**31 - 1))
def test_backup_braking_meets_every_row_at_once(n, seed):
    """(B6), (B11): whatever the state (barriers of any sign, dead and faulted partners, walls),
    the sampled-data backup (full braking clipped to the exact guards) meets every wall, pair,
    obstacle and guard row robot i builds, and the velocity rows while h3 >= -2 U |v| / gamma:
    the braking family's hard QP is never empty."""
    rng = np.random.default_rng(seed)
    ids, P, V, U, dead, faulted = random_crowd(rng, n)
    A, b, slots, out = crowd_rows(0, ids, P, V, U, dead, faulted)
    low_x, high_x, low_y, high_y = out[9:13]
    assert low_x <= high_x and low_y <= high_y
    u = np.array(braking.backup_braking(*V[0], U[0], *out[9:13]))
    assert np.all(np.abs(u) <= U[0])
    own = (slots != 2) & (slots != 3)
    assert np.all(A[own] @ u <= b[own] + 1e-12)
    assert low_x <= u[0] <= high_x and low_y <= u[1] <= high_y
    h3, a3, b3 = velocity_rows(V[0], 2.0, G, KL)
    ok = h3 >= -2 * U[0] * np.abs(V[0]) / G
    assert np.all((a3 * u <= b3 + 1e-12)[ok])


@ref.examples(150)
@given(d=near, vi=vel, vj=vel, Ui=acc, Uj=acc, idi=st.integers(1, 30), idj=st.integers(1, 30),
       rest_i=st.booleans())  # fmt: skip
@example(d=np.array([0.0, 0.8]), vi=np.zeros(2), vj=np.array([0.0, -1.0]), Ui=0.3, Uj=0.3,
         idi=3, idj=20, rest_i=True)  # fmt: skip
def test_split_is_identical_from_both_sides_and_sums_to_one(d, vi, vj, Ui, Uj, idi, idj, rest_i):
    """(B7): both robots compute bit-identical H, budget Q and reserve from the same state, each
    among other neighbours (step_rows); the shares sum to 1; a robot that does not approach along
    e (at rest, receding, or slower than z_s) gets share 0 (1/2 if neither approaches) and an
    empty row (a = 0, b >= 0 when H >= 0): it is never asked to accelerate."""
    assume(idi != idj)
    if rest_i:
        vi = np.zeros(2)
    pi = np.array([2.5, 12.0])
    pj = pi + d
    rng = np.random.default_rng(idi * 31 + idj)
    others = pi + rng.normal(0, 2, (3, 2))
    ids = np.array([idi, 100, idj, 101, 102])
    P = np.vstack([pi, others[:1], pj, others[1:]])
    V = np.vstack([vi, rng.uniform(-1, 1, (1, 2)), vj, rng.uniform(-1, 1, (2, 2))])
    U = np.array([Ui, 0.3, Uj, 0.4, 0.5])
    Ai, bi, si, out_i = crowd_rows(0, ids, P, V, U)
    Aj, bj, sj, out_j = crowd_rows(2, ids, P, V, U)
    hi, ai, bri, share_i, qi, rho_i, e, gi = row(pi, vi, Ui, pj, vj, Uj, idi < idj)
    hj, aj, brj, share_j, qj, rho_j, ej, gj = row(pj, vj, Uj, pi, vi, Ui, idj < idi)
    assert (hi, qi, rho_i) == (hj, qj, rho_j) and np.array_equal(e, -ej)
    assert 0.0 <= share_i <= 1.0 and share_i + share_j == pytest.approx(1.0, abs=2e-16)
    # the same rows inside step_rows (slot 4 + k of the k-th other robot: j is i's second, i is
    # j's first)
    assert np.array_equal(Ai[si == 4 + 1], ai[None]) and bi[si == 4 + 1][0] == bri
    assert np.array_equal(Aj[sj == 4 + 0], aj[None]) and bj[sj == 4 + 0][0] == brj
    for v, U_k, a, b, share, other_v, other_U, ee in (
        (vi, Ui, ai, bri, share_i, vj, Uj, e),
        (vj, Uj, aj, brj, share_j, vi, Ui, -e),
    ):
        z = np.where(ee > 0, 1.0, -1.0) * v
        zo = np.where(-ee > 0, 1.0, -1.0) * other_v
        on = ee != 0  # the axes that count along e
        if not np.any(on & (z > 0) & (z * SD.r > U_k)):
            assert np.all(a == 0.0)
            assert share == (0.0 if np.any(on & (zo > 0) & (zo * SD.r > other_U)) else 0.5)
            if hi >= 0:
                assert b >= 0.0


def players_crowd(rng, n):
    """Random states of n + 1 robots and a player for robot 0 of a braking game."""
    from rlgl_doll.schedule import Schedule
    from rlgl_player.controller import Crowd, Player
    from rlgl_player.params import PlayerParams

    ids, P, V, U, dead, faulted = random_crowd(rng, n)
    P[:, 0] = np.clip(P[:, 0], 0.4, LX - 0.4)
    P[:, 1] = np.clip(P[:, 1], 0.4, 20.0)
    params = PlayerParams(barrier='braking', n_robots=n + 1, robot_id=int(ids[0]),
                          accel_limit=float(U[0]), speed_limit=2.0, eta=1.2)  # fmt: skip
    player = Player(params, Schedule.paper())
    return player, Crowd.of(ids, P, V, U, obstacle=dead, faulted=faulted)


@ref.examples(100)
@given(n=st.integers(1, 6), seed=st.integers(0, 2**31 - 1), t=fl(0.0, 70.0))
def test_the_filter_only_ever_brakes(n, seed, t):
    """Every nonzero row coefficient on an axis has the sign of its velocity, and the guards only
    ask for braking (to rest, or through it), so the applied input never pushes an axis further
    in its direction of motion than the box-clipped nominal input: the filter never makes a robot
    move faster, nor asks a robot at rest to move."""
    rng = np.random.default_rng(seed)
    player, crowd = players_crowd(rng, n)
    r = player.act(t, crowd, 0)
    v = np.array([crowd.vx[0], crowd.vy[0]])
    U = player.params.accel_limit
    u_c = np.clip(r.u_nominal, -U, U)
    push = np.sign(v) * (r.u - u_c)
    # a receding axis may be braked less than nominal, down to rest within the step (its guard)
    to_rest = np.abs(r.u + SD.r * v) <= 1e-12
    assert np.all((push <= 1e-4) | to_rest), (r.u, r.u_nominal, v)
    at_rest = v == 0
    assert np.all(r.u[at_rest] * u_c[at_rest] >= 0)
    assert np.all(np.abs(r.u[at_rest]) <= np.abs(u_c[at_rest]) + 1e-4)
    assert r.qp.status == 0  # (B6): never empty


# ---------------------------------------------------------------------- the zero set
@ref.examples(40)
@given(e=unit, vi=vel, vj=vel, Ui=acc, Uj=acc, ki=kap, kj=kap, side=fl(-1.5, 1.5))
@example(e=np.array([0.0, 1.0]), vi=np.array([0.0, 2.0]), vj=np.array([0.0, -2.0]), Ui=0.2,
         Uj=0.2, ki=KL, kj=KL, side=0.0)  # fmt: skip
def test_zero_set_is_reached_only_where_a_stop_is_still_possible(e, vi, vj, Ui, Uj, ki, kj, side):
    """A state ON the zero set (h_e = 0, j placed there): if both robots brake fully within their
    own U (exact continuous solution, any kappas in range, starts at rest included), h_e never
    decreases and the distance never drops below Ds, until both are at rest."""
    pi = np.array([2.5, 12.0])
    pj = pi + e * (DS + travel_bound(e, vi, Ui) + travel_bound(-e, vj, Uj))
    pj = pj + side * np.array([-e[1], e[0]])
    assert h_e(pi, vi, Ui, pj, vj, Uj, e) == pytest.approx(0.0, abs=1e-12)
    times = stop_times(vi, Ui, ki) + stop_times(vj, Uj, kj)
    T = max(times, default=0.0)
    prev = -np.inf
    for t in np.unique(np.concatenate([np.linspace(0, T, 400), times, [T + 1.0]])):
        Pi, Vi = exact_full_braking(pi, vi, Ui, ki, t)
        Pj, Vj = exact_full_braking(pj, vj, Uj, kj, t)
        h = h_e(Pi, Vi, Ui, Pj, Vj, Uj, e)
        assert h >= -1e-12 and h >= prev - 1e-12
        assert np.hypot(*(Pj - Pi)) >= DS - 1e-12
        prev = h
    assert np.all(Vi == 0) and np.all(Vj == 0)


@ref.examples(100)
@given(v=fl(0.0, 2.0), U=acc)
def test_zero_set_is_tight_at_kappa_low_and_beta_u(v, U):
    """Nothing else is hidden: on H = 0 against a dead robot ahead along x, a robot with
    kappa_low braking at exactly beta U stops exactly at Ds (integrated independently)."""
    pi = np.array([1.0, 5.0])
    pj = pi + np.array([DS + braking.braking_distance(v, U, KL, BETA), 0.0])
    h, *_, e, _ = row(pi, np.array([v, 0.0]), U, pj, np.zeros(2), 0.3, kind=DEAD)
    assert h == pytest.approx(0.0, abs=1e-12) and np.array_equal(e, [1.0, 0.0])
    stop = ref.full_braking_stop(v, BETA * U, KL)[1]
    assert pj[0] - (pi[0] + stop) == pytest.approx(DS, abs=1e-9)


# ---------------------------------------------------------------------- (B11) sampled data
KAPPAS = np.linspace(KL, KU, 7)


@ref.examples(200)
@given(z=fl(0.0, 1.0), U=acc, frac_w=fl(0, 1))
@example(z=1e-9, U=0.2, frac_w=1.0)
def test_slow_stop_ends_the_step_not_approaching_having_travelled_at_most_d(z, U, frac_w):
    """(B11): an axis approaching at 0 < z <= z_s that holds any w = sigma u in
    [-U, slow_stop(z)] over one exact ZOH step, with any kappa in range, travels at most D(z) and
    ends it not approaching (up to the stop-at-kappa_up case, whose leftover f z costs D(f z),
    below 1e-12 m): the stop costs the barrier nothing. slow_stop >= -U: always possible."""
    z = z * U / SD.r
    assume(z > 0)
    w_stop = braking.slow_stop(z, U, KL, BETA, SD.r, SD.phi1_low, SD.phi2_up)
    assert -U <= w_stop <= -SD.r * z
    w = w_stop - (1.0 - frac_w) * (U + w_stop)  # from w_stop (frac_w = 1) down to -U
    D = braking.braking_distance(z, U, KL, BETA)
    for kappa in KAPPAS:
        p1, v1 = step([0.0, 0.0], [z, 0.0], [w, 0.0], kappa)
        loss = p1[0] + braking.braking_distance(v1[0], U, KL, BETA) - D
        assert loss <= 1e-12, (kappa, p1[0], D)
        assert v1[0] <= 2e-3 * z


@ref.examples(150)
@given(y=fl(0, 2), U=acc, frac_w=fl(0, 1), kappa=kap)
def test_receding_guard_and_credit_over_a_step(y, U, frac_w, kappa):
    """(B11): a robot receding at y that brakes its receding motion at most to rest (the guard,
    w <= r y) and at most at U ends the step not approaching, and recedes by at least
    credit(y) dt, for every kappa in range; 0 <= credit(y) <= y (the continuous credit)."""
    w = frac_w * min(U, SD.r * y)
    p1, v1 = step([0.0, 0.0], [-y, 0.0], [w, 0.0], kappa)
    credit = braking.receding_credit(y, U, SD.r, SD.phi1_up, SD.phi2_low, DT)
    assert -1e-15 <= credit <= y + 1e-15
    assert -p1[0] >= credit * DT - 1e-15
    assert v1[0] <= 1e-15


def one_step(rng, target_h):
    """A random pair placed at H about target_h, inputs meeting both robots' rows and exact guards
    (random directions from the backup braking, which meets them), and the pair's h_e (at the
    maximiser) after one exact ZOH step for extreme and random kappas."""
    U = rng.uniform(0.2, 0.5, 2)
    V = rng.uniform(-2, 2, (2, 2)) * (rng.random((2, 2)) < 0.8)
    V *= rng.choice([1.0, 1.0, 3e-3], (2, 1))
    a = rng.uniform(0, 2 * np.pi)
    P = np.array([[2.5, 10.0], [2.5 + 2 * math.cos(a), 10.0 + 2 * math.sin(a)]])
    for _ in range(3):
        h, *_, e, _ = row(P[0], V[0], U[0], P[1], V[1], U[1])
        P[1] += e * (target_h - h)
    h, *_, e, _ = row(P[0], V[0], U[0], P[1], V[1], U[1])
    us = []
    for i in (0, 1):
        A, b, slots, out = crowd_rows(i, [1, 2], P, V, U, speed_limit=2.5)
        low = np.array([out[9], out[11]])
        high = np.array([out[10], out[12]])
        u = np.array(braking.backup_braking(*V[i], U[i], *out[9:13]))
        d = rng.uniform(-U[i], U[i], 2) - u
        lam = 1.0
        for a_r, b_r in zip(A, b):
            if a_r @ d > 0:
                lam = min(lam, max(b_r - a_r @ u, 0.0) / (a_r @ d))
        us.append(np.clip(u + lam * d, low, high))
    hs = []
    for ki, kj in ((KL, KL), (KU, KU), (KL, KU), (KU, KL), tuple(rng.uniform(KL, KU, 2))):
        P1, V1 = zoh_step(P, V, np.array(us), np.array([ki, kj]), DT)
        hs.append(h_e(P1[0], V1[0], U[0], P1[1], V1[1], U[1], e))
    return h, min(hs), U


def test_one_step_from_outside_the_guard_band_cannot_cross_zero():
    """(B11): from H >= GUARD_BAND, both robots meeting their rows (any inputs in the box
    otherwise), one exact ZOH step keeps h_e >= 0 for every kappa (3000 pairs x 5 kappa pairs,
    fast and slow velocities of both signs)."""
    rng = np.random.default_rng(11)
    worst = np.inf
    for _ in range(3000):
        h, h1, _ = one_step(rng, BAND * rng.uniform(1.0, 3.0))
        assert h >= BAND - 1e-9
        worst = min(worst, h1)
    assert worst >= 0.0


def curvature_loss(U):
    """The second-order part of one step (B11): the rows hold the CBF condition at the sample,
    and each robot-axis term F of h_e' changes over the step at most at
    |dF/dt| <= a (1 + a / (beta U) + kappa_up V / (beta U)), a = U + kappa_up V (V = 2 here), so h
    loses at most sqrt(2) dt^2 / 2 sum_k |dF_k/dt| beyond the condition."""
    a = U + KU * 2.0
    return (
        math.sqrt(2) * DT**2 / 2 * float(np.sum(a * (1 + a / (BETA * U) + KU * 2.0 / (BETA * U))))
    )


def test_one_step_inside_the_guard_band_keeps_the_cbf_condition_to_second_order():
    """(B11): with H < GUARD_BAND the guards are on and slow axes stop without loss; one step
    gives h+ >= (1 - gamma dt) h for h >= 0 and h+ >= h for h < 0, up to the second-order
    curvature term of the fast axes (3000 pairs x 5 kappa pairs, fast and slow velocities)."""
    rng = np.random.default_rng(12)
    for _ in range(3000):
        h, h1, U = one_step(rng, rng.uniform(-1e-3, BAND))
        floor = (1 - G * DT) * h if h >= 0 else h
        assert h1 >= floor - curvature_loss(U), (h, h1)
