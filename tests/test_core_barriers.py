"""Barrier functions: derivatives checked numerically along the TRUE dynamics, and every
robust bound shown to be on the safe side for every admissible kappa."""

import numpy as np
import pytest
import references as ref
from hypothesis import assume, given
from hypothesis import strategies as st

from rlgl_player.barriers import (
    pair_hddot,
    pair_row,
    pair_rows,
    playground_hddot,
    playground_rows,
    redundant_over_box,
    redundant_rows,
    velocity_hdot,
    velocity_rows,
)
from rlgl_player.controller import candidate_radius_of
from rlgl_world.core.dynamics import zoh_step

KL, KU = 0.0141, 0.2368
LX, LY, R0, D0, G = 5.0, 35.0, 0.3, 0.4, 5.0

fl = st.floats
vel = st.tuples(fl(-2, 2), fl(-2, 2)).map(np.array)
inp = st.tuples(fl(-0.5, 0.5), fl(-0.5, 0.5)).map(np.array)
pos = st.tuples(fl(0.2, 4.8), fl(0.2, 34.8)).map(np.array)
kap = fl(KL, KU)
SET = ref.examples(150)


def traj(p, v, u, kappa, taus):
    """States along the true dynamics (exact ZOH, itself checked against solve_ivp)."""
    out = [zoh_step(p[None], v[None], u[None], np.array([kappa]), t) for t in taus]
    return [(a[0], b[0]) for a, b in out]


def num_derivs(hfun, p, v, u, kappa, e=1e-4):
    (pm, vm), (p0, v0), (pp, vp) = traj(p, v, u, kappa, [-e, 0.0, e])
    hm, h0, hp = hfun(pm, vm), hfun(p0, v0), hfun(pp, vp)
    return (hp - hm) / (2 * e), (hp - 2 * h0 + hm) / (e * e)


# ----------------------------------------------------------------- derivatives
@SET
@given(p=pos, v=vel, u=inp, kappa=kap)
def test_playground_hdot_hddot_numerical(p, v, u, kappa):
    def hf(P, V):
        return playground_rows(P, V, LX, LY, R0, G, KU)[0]

    d1, d2 = num_derivs(hf, p, v, u, kappa)
    _, hdot, _, _ = playground_rows(p, v, LX, LY, R0, G, KU)
    np.testing.assert_allclose(hdot, d1, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(playground_hddot(p, v, u, kappa, LX, LY), d2, rtol=1e-4, atol=2e-4)


@SET
@given(p=pos, v=vel, u=inp, kappa=kap, pj=pos, vj=vel, uj=inp, kj=kap)
def test_pair_hdot_hddot_numerical(p, v, u, kappa, pj, vj, uj, kj):
    assume(np.linalg.norm(p - pj) > 0.2)
    P0 = np.stack([p, pj])
    V0 = np.stack([v, vj])
    U0 = np.stack([u, uj])
    K = np.array([kappa, kj])

    def h_at(t):
        P, V = zoh_step(P0, V0, U0, K, t)
        h, hd, _, _ = pair_rows(P[0], V[0], 0.3, P[1:], V[1:], [0.4], [False], D0, G, KL, KU)
        return h[0], hd[0]

    e = 1e-4
    (hm, _), (h0, hd0), (hp, _) = h_at(-e), h_at(0.0), h_at(e)
    np.testing.assert_allclose(hd0, (hp - hm) / (2 * e), rtol=1e-6, atol=1e-6)
    hdd = pair_hddot(p, v, u, kappa, pj[None], vj[None], uj[None], [kj])[0]
    np.testing.assert_allclose(hdd, (hp - 2 * h0 + hm) / e**2, rtol=1e-3, atol=5e-4)


@SET
@given(v=vel, u=inp, kappa=kap)
def test_velocity_hdot_numerical(v, u, kappa):
    def hf(P, V):
        return velocity_rows(V, 1.8, G, KL)[0]

    d1, _ = num_derivs(hf, np.zeros(2), v, u, kappa)
    np.testing.assert_allclose(velocity_hdot(v, u, kappa), d1, rtol=1e-6, atol=1e-7)


# ----------------------------------------------------------------- robust bounds
@SET
@given(p=pos, v=vel, u=inp, kappa=kap)
def test_playground_robust_bound_safe_for_all_kappa(p, v, u, kappa):
    """A u <= b  =>  psi = h'' + 2 g h' + g^2 h >= 0 for the true kappa (eq:first-const):
    psi + A u is u-independent and must be >= b."""
    h, hdot, a, b = playground_rows(p, v, LX, LY, R0, G, KU)
    psi = playground_hddot(p, v, u, kappa, LX, LY) + 2 * G * hdot + G * G * h
    b_true = psi + a * u
    assert np.all(b <= b_true + 1e-9 * (1 + np.abs(b_true)))
    # and with u on the row's boundary the true condition holds
    for m in range(2):
        if abs(a[m]) > 1e-6:
            um = u.copy()
            um[m] = b[m] / a[m]
            psi_m = playground_hddot(p, v, um, kappa, LX, LY)[m] + 2 * G * hdot[m] + G * G * h[m]
            assert psi_m >= -1e-7 * (1 + abs(b[m]))


@SET
@given(
    p=pos, v=vel, pj=pos, vj=vel, ki=kap, kj=kap, Ui=fl(0.2, 0.5), Uj=fl(0.2, 0.5), ui=inp, uj=inp
)
def test_pair_split_safe_for_all_kappa_pairs(p, v, pj, vj, ki, kj, Ui, Uj, ui, uj):
    """eq:second-const: if robot i satisfies its row and robot j ITS row (computed by j,
    with its own robust bound), the true pair ECBF condition holds for every
    (kappa_i, kappa_j) in the box."""
    d = np.linalg.norm(p - pj)
    assume(d > 0.05)
    h, hdot, Ai, bi = pair_rows(p, v, Ui, pj[None], vj[None], [Uj], [False], D0, G, KL, KU)
    _, _, Aj, bj = pair_rows(pj, vj, Uj, p[None], v[None], [Ui], [False], D0, G, KL, KU)
    hdd = pair_hddot(p, v, ui, ki, pj[None], vj[None], uj[None], [kj])[0]
    psi_d = d * (hdd + 2 * G * hdot[0] + G * G * h[0])
    # b_true: the u-independent part; A_ij u_ij = Ai u_i + Aj u_j (Aj = -Ai)
    b_true = psi_d + Ai[0] @ ui + Aj[0] @ uj
    scale = 1 + abs(b_true)
    # each robot's UNshared bound is below the truth, so the split sums to a valid bound
    share_i, share_j = Ui / (Ui + Uj), Uj / (Ui + Uj)
    assert bi[0] / share_i <= b_true + 1e-9 * scale
    assert bj[0] / share_j <= b_true + 1e-9 * scale
    assert bi[0] + bj[0] <= b_true + 1e-9 * scale
    # project both inputs onto their row boundaries: the true condition still holds
    n2 = Ai[0] @ Ai[0]
    ui_b = ui + (bi[0] - Ai[0] @ ui) / n2 * Ai[0]
    uj_b = uj + (bj[0] - Aj[0] @ uj) / n2 * Aj[0]
    hdd_b = pair_hddot(p, v, ui_b, ki, pj[None], vj[None], uj_b[None], [kj])[0]
    assert hdd_b + 2 * G * hdot[0] + G * G * h[0] >= -1e-8 * scale / d


@SET
@given(p=pos, v=vel, pj=pos, ki=kap, ui=inp, vj=vel)
def test_obstacle_row_safe_for_all_kappa(p, v, pj, ki, ui, vj):
    """h_ij,4: obstacle frozen (v_j = 0, u_j = 0), robot i takes the whole constraint;
    the reported velocity of the obstacle is ignored."""
    d = np.linalg.norm(p - pj)
    assume(d > 0.05)
    h, hdot, A, b = pair_rows(p, v, 0.3, pj[None], vj[None], [0.4], [True], D0, G, KL, KU)
    z = np.zeros((1, 2))
    hdd = pair_hddot(p, v, ui, ki, pj[None], z, z, [KL])[0]
    b_true = d * (hdd + 2 * G * hdot[0] + G * G * h[0]) + A[0] @ ui
    assert b[0] <= b_true + 1e-9 * (1 + abs(b_true))
    np.testing.assert_allclose(hdot[0], (p - pj) @ v / d)


@SET
@given(v=vel, u=inp, kappa=kap, V=fl(1.5, 2.0))
def test_velocity_robust_bound_safe_for_all_kappa(v, u, kappa, V):
    """eq:third-const: b <= the true bound h' + gamma h + A u for any kappa."""
    h, a, b = velocity_rows(v, V, G, KL)
    b_true = velocity_hdot(v, u, kappa) + G * h + a * u
    assert np.all(b <= b_true + 1e-12 * (1 + np.abs(b_true)))


# ----------------------------------------------------------------- filter
@ref.examples(300)
@given(
    a=st.tuples(fl(-40, 40), fl(-40, 40)).map(np.array),
    b=fl(-50, 50),
    U=fl(0.2, 0.5),
    us=st.lists(st.tuples(fl(-1, 1), fl(-1, 1)), min_size=1, max_size=20),
)
def test_filter_never_drops_a_row_that_can_be_active(a, b, U, us):
    """A row declared redundant holds at every point of the box (random points and the 4
    corners); one not declared redundant is violated at some corner (the rule is tight)."""
    red = bool(redundant_over_box(a[None], np.array([b]), U)[0])
    corners = U * np.array([[1, 1], [1, -1], [-1, 1], [-1, -1]])
    pts = np.vstack([U * np.array(us), corners])
    if red:
        assert np.all(pts @ a <= b + 1e-12)
    else:
        assert np.any(corners @ a > b)


# ----------------------------------------------------------------- the paper's formulas
@SET
@given(p=pos, v=vel, radius=fl(0.05, 0.5))
def test_playground_rows_are_the_papers_formulas(p, v, radius):
    """eq:CBF1 with the 1.1 r0 margin and the rows of eq:first-const, restated in
    tests/references.py from the text."""
    h, hdot, a, b = playground_rows(p, v, LX, LY, radius, G, KU)
    np.testing.assert_allclose(h, ref.h1(p, LX, LY, radius), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(hdot, ref.h1_dot(p, v, LX, LY), rtol=1e-12, atol=1e-12)
    e = p - np.array([LX, LY]) / 2
    np.testing.assert_allclose(a, 2 * e, rtol=1e-12)
    expected_b = (
        -2 * KU * np.abs(e * v)
        - 2 * v**2
        + G**2 * ref.h1(p, LX, LY, radius)
        + 2 * G * ref.h1_dot(p, v, LX, LY)
    )
    np.testing.assert_allclose(b, expected_b, rtol=1e-12, atol=1e-9)


def test_playground_barrier_is_zero_at_the_margin():
    """h1 = 0 exactly where the disk centre is 1.1 r0 from a wall, on both sides."""
    for x in (1.1 * R0, LX - 1.1 * R0):
        h = playground_rows(np.array([x, LY / 2]), np.zeros(2), LX, LY, R0, G, KU)[0]
        assert abs(h[0]) < 1e-12
    h = playground_rows(np.array([LX / 2, LY - 1.1 * R0]), np.zeros(2), LX, LY, R0, G, KU)[0]
    assert abs(h[1]) < 1e-12
    assert playground_rows(np.array([R0, 1.0]), np.zeros(2), LX, LY, R0, G, KU)[0][0] < 0


@SET
@given(p=pos, v=vel, pj=pos, vj=vel, Ui=fl(0.2, 0.5), Uj=fl(0.2, 0.5), d0=fl(0.2, 0.8))
def test_pair_rows_are_the_papers_formulas(p, v, pj, vj, Ui, Uj, d0):
    """h_ij,2, its derivative, A_ij,2 = -p_ij^T and robot i's share U_i/(U_i+U_j) of b_ij,2
    (eq:second-const); against an obstacle (h_ij,4) v_j = 0 and robot i takes it all."""
    assume(np.linalg.norm(p - pj) > 0.05)
    h, hdot, A, b = pair_rows(
        p, v, Ui, np.stack([pj, pj]), np.stack([vj, vj]), [Uj, Uj], [False, True], d0, G, KL, KU
    )
    assert h[0] == h[1] == pytest.approx(ref.h2(p, pj, d0), rel=1e-12, abs=1e-12)
    assert hdot[0] == pytest.approx(ref.h2_dot(p, v, pj, vj), rel=1e-9, abs=1e-12)
    np.testing.assert_allclose(A, [pj - p, pj - p], rtol=1e-12, atol=1e-12)
    b_ij = ref.b_pair(p, v, pj, vj, d0, G, KL, KU)
    assert b[0] == pytest.approx(Ui / (Ui + Uj) * b_ij, rel=1e-9, abs=1e-9)
    b_obstacle = ref.b_pair(p, v, pj, np.zeros(2), d0, G, KL, KU)
    assert b[1] == pytest.approx(b_obstacle, rel=1e-9, abs=1e-9)


def test_pair_share_goes_to_the_weaker_brake():
    """The robot with the larger U takes the larger share: U_i / (U_i + U_j)."""
    p, pj, v = np.array([2.5, 5.0]), np.array([2.5, 6.0]), np.array([0.0, 1.0])
    _, _, _, b_weak = pair_rows(
        p, v, 0.2, pj[None], np.zeros((1, 2)), [0.6], [False], D0, G, KL, KU
    )
    _, _, _, b_strong = pair_rows(
        p, v, 0.6, pj[None], np.zeros((1, 2)), [0.2], [False], D0, G, KL, KU
    )
    assert b_strong[0] == pytest.approx(3 * b_weak[0], rel=1e-12)
    assert b_weak[0] == pytest.approx(
        0.25 * ref.b_pair(p, v, pj, np.zeros(2), D0, G, KL, KU), rel=1e-12
    )


@SET
@given(v=vel, V=fl(1.5, 2.0))
def test_velocity_rows_are_the_papers_formulas(v, V):
    """eq:CBF3 and eq:third-const: A = 2 v_m, b = 2 kappa_low v_m^2 + gamma h_3m."""
    h, a, b = velocity_rows(v, V, G, KL)
    np.testing.assert_allclose(h, ref.h3(v, V), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(a, 2 * v, rtol=1e-12)
    np.testing.assert_allclose(b, 2 * KL * v**2 + G * ref.h3(v, V), rtol=1e-12, atol=1e-12)


@SET
@given(p=pos, v=vel, pj=pos, vj=vel, ki=kap, kj=kap, ui=inp, Uj=fl(0.2, 0.5))
def test_faulted_robot_row_safe_for_all_kappa(p, v, pj, vj, ki, kj, ui, Uj):
    """A faulted robot j moves on under the world's maximum braking u_j = -U_j sign(v_j) and
    does not cooperate: robot i's row alone keeps the true pair ECBF condition, for every
    kappa_i, kappa_j in the box."""
    d = np.linalg.norm(p - pj)
    assume(d > 0.05)
    h, hdot, ax, ay, b = pair_row(*p, *v, 0.3, *pj, *vj, Uj, False, D0, G, KL, KU, True)
    uj = -Uj * np.sign(vj)
    hdd = pair_hddot(p, v, ui, ki, pj[None], vj[None], uj[None], [kj])[0]
    b_true = d * (hdd + 2 * G * hdot + G * G * h) + np.array([ax, ay]) @ ui
    assert b <= b_true + 1e-9 * (1 + abs(b_true))


@SET
@given(
    v=vel,
    vj=vel,
    Ui=fl(0.05, 1.0),
    Uj=fl(0.05, 1.0),
    angle=fl(0.0, 2 * np.pi),
    beyond=fl(0.0, 20.0),
    kind=st.sampled_from(['cooperating', 'obstacle', 'faulted']),
)
def test_a_neighbour_beyond_the_candidate_radius_has_a_redundant_row(
    v, vj, Ui, Uj, angle, beyond, kind
):
    """The candidate rule (controller module docstring) is exact: a neighbour farther than
    R_i = candidate_radius_of(...), with every speed at most the crowd's largest and U_j at most
    its largest accel limit, has a row that holds for every u in the box, so leaving it out
    cannot change the QP."""
    speed_max = max(np.hypot(*v), np.hypot(*vj))
    R = candidate_radius_of(Ui, D0, G, KL, KU, speed_max, max(Ui, Uj))
    p = np.array([2.5, 17.0])
    pj = p + (R + beyond) * np.array([np.cos(angle), np.sin(angle)])
    obstacle, faulted = kind == 'obstacle', kind == 'faulted'
    vj = np.zeros(2) if obstacle else vj
    _, _, ax, ay, b = pair_row(*p, *v, Ui, *pj, *vj, Uj, obstacle, D0, G, KL, KU, faulted)
    assert redundant_rows(ax, ay, b, Ui), (R, ax, ay, b)
