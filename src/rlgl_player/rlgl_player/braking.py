"""Braking-distance barriers, the ``braking`` barrier family: rows ``a^T u_i <= b`` that are
robust to the unknown friction and never ask for more than the input box can give.

Pure numpy and numba, no ROS. The derivation is ``docs/braking_barrier.md``; the tags (B1)..(B12)
below are that document's. The conventions are ``barriers.py``'s: rows act on the player's own
input only, arguments are given by component, and the functions named ``*_hdot`` /
``own_term_true`` evaluate TRUE derivatives with a given kappa (the tests use them, the
controller never does).

In short, with ``z`` an approach speed along one axis and ``D`` the braking distance (B1):

- pair (B3): ``h_e = e^T (p_j - p_i) - Ds - B_i(e, v_i) - B_j(-e, v_j)`` for a unit direction
  ``e`` of a fixed grid, ``B_k(e, v) = sum_m |e_m| D_k(sign(e_m) v_m)``: how far robot k can
  travel along ``e`` while braking fully, for every kappa. The pair's barrier is
  ``H = max_e h_e``, and the rows are written for the maximiser. ``H >= 0`` implies
  ``|p_i - p_j| >= Ds``.
- each robot's share of ``h_e' >= -gamma h_e`` involves only its own input and friction
  (B4, B5); full braking meets every row of every pair, wall and obstacle at once (B6).
- a robot that does not approach along ``e`` gets no constraint (share 0); the approaching robot
  takes the rest (B7). Walls (B8) and dead robots (B9) are the same barrier with a static
  partner; faulted robots (status FAULT) a moving partner that does not cooperate: the player
  takes the whole constraint.
- sampled data (B11): axes slower than one step of braking are left to per-axis guards within
  ``GUARD_BAND`` of the zero set, and the receding credit is the one a held input keeps.

``step_rows`` writes every row of one player's QP into ``qp.SafetyQP``'s row buffers (slots
0-1 walls, 2-3 velocity, 4 + k the k-th other robot, the last 4 the guards) and prepares them
with ``qp.prepare_rows``. ``crowd_walls`` and ``crowd_pairs`` recompute the barrier values of
whole games for the analysis, with the same kernels; the summary's pass over the pairs calls
``crowd_pair`` itself.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from .barriers import PLAYGROUND_MARGIN, velocity_axis
from .model import zoh_coefficients
from .nominal import estimated_braking_distance
from .qp import pairs_in_qp, prepare_rows

__all__ = [
    'BETA',
    'THETA',
    'N_DIRECTIONS',
    'GUARD_BAND',
    'GUARD_SLACK',
    'DIRECTIONS',
    'COOPERATING',
    'DEAD',
    'FAULTED',
    'SampledData',
    'sampled_data',
    'direction_grid',
    'braking_distance',
    'braking_distance_slope',
    'slow_stop',
    'guard_bounds',
    'pair_barrier',
    'pair_barrier_e',
    'own_terms',
    'receding_credit',
    'pair_row',
    'wall_axis',
    'step_rows',
    'crowd_walls',
    'crowd_pair',
    'crowd_pairs',
    'guarded',
    'backup_braking',
    'pair_hdot',
    'own_term_true',
    'wall_hdot',
]

#: (B1) the barrier's braking distance assumes the deceleration ``BETA U_i``: the remaining
#: ``(1 - BETA) U_i`` is the reserve that keeps the rows feasible below the zero set (B6, B7).
BETA = 0.9
#: (B7) fraction of the reserve a row may demand for recovery when ``h < 0``.
THETA = 0.5
#: size of the fixed direction grid of (B3), 10 degrees apart.
N_DIRECTIONS = 36
#: (B11) h below which the per-axis guards act (m); above it one step cannot reach h < 0.
GUARD_BAND = 2e-3
#: (B11) numerical width of a guard (m/s^2): ``sigma u <= -r z + GUARD_SLACK``, so that an axis
#: guarded from both sides is a thin interval, not an equality OSQP meets only to its tolerance.
GUARD_SLACK = 1e-4

#: kinds of partner of a pair row
COOPERATING, DEAD, FAULTED = 0, 1, 2


def direction_grid(n: int = N_DIRECTIONS) -> np.ndarray:
    """(n, 2) unit vectors ``(cos 2 pi k / n, sin 2 pi k / n)`` of (B3); components below 1e-15
    are set to exactly 0, so the axis directions are exact."""
    if isinstance(n, bool) or int(n) != n or n < 4:
        raise ValueError(f'n = {n!r}: the direction grid needs an integer >= 4')
    angle = 2.0 * np.pi * np.arange(int(n)) / int(n)
    grid = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    grid[np.abs(grid) < 1e-15] = 0.0
    return grid


#: the grid of (B3) every player and the analysis use
DIRECTIONS = direction_grid()


# ------------------------------------------------------------------------------- (B1)
@njit(cache=True)
def braking_distance(z, accel_limit, kappa_low, beta):
    """Braking distance (B1) of an approach speed z (only ``z^+ = max(z, 0)`` counts)::

        D(z) = int_0^{z^+} s / (beta U + kappa_low s) ds
             = (beta U / kappa_low^2) (a - log1p(a)),   a = kappa_low z^+ / (beta U)

    the distance ``z' = -beta U - kappa_low z`` covers from ``z^+`` to rest:
    ``nominal.estimated_braking_distance`` with ``beta U`` for U. It bounds the travel under full
    braking ``z' = -U - kappa z`` for every ``kappa >= kappa_low`` (B2). C^1 in z, D(0) = 0."""
    return estimated_braking_distance(max(z, 0.0), beta * accel_limit, kappa_low)


@njit(cache=True)
def braking_distance_slope(z, accel_limit, kappa_low, beta):
    """``D'(z) = z^+ / (beta U + kappa_low z^+)`` of (B1) (0 for ``z <= 0``)."""
    zp = max(z, 0.0)
    return zp / (beta * accel_limit + kappa_low * zp)


class SampledData(NamedTuple):
    """The constants of (B11) for one (dt, kappa_low, kappa_up), from eq:robot's exact ZOH step
    ``v+ = rho v + phi1 u``, ``p+ = p + phi1 v + phi2 u`` (rho, phi1, phi2 and rho / phi1 decrease
    in kappa).

    r = rho(kappa_up) / phi1(kappa_up) (about 1/dt): a receding axis (``z <= 0``) that holds
    ``sigma u <= -r z`` ends the step not approaching for every kappa in range, and ``z_s = U / r``
    is the largest approach speed the same input stops within a step. phi1_up, phi1_low,
    phi2_up, phi2_low: phi1 and phi2 at kappa_up and kappa_low; dt the period."""

    r: float
    phi1_up: float
    phi1_low: float
    phi2_up: float
    phi2_low: float
    dt: float


def sampled_data(dt: float, kappa_low: float, kappa_up: float) -> SampledData:
    decay_up, phi1_up, phi2_up = (float(c) for c in zoh_coefficients(kappa_up, dt))
    _, phi1_low, phi2_low = (float(c) for c in zoh_coefficients(kappa_low, dt))
    return SampledData(decay_up / phi1_up, phi1_up, phi1_low, phi2_up, phi2_low, float(dt))


@njit(cache=True)
def slow_stop(z, accel_limit, kappa_low, beta, r, phi1_low, phi2_up):
    """(B11) the guard of an axis approaching its partner at ``0 < z <= z_s``: the largest
    ``w = sigma u`` that ends the step not approaching (``w <= -r z``) AND travels no more than
    the braking distance the barrier counts, ``phi1 z + phi2 w <= D(z)`` for every kappa (phi1 at
    kappa_low, phi2 at kappa_up: the largest travel of a braking w < 0)::

        w_stop(z) = min(-r z, (D(z) - phi1(kappa_low) z) / phi2(kappa_up))

    Below about ``beta U dt`` the second bound is the smaller: the axis brakes through rest within
    the step, for a stop exactly at the step's end would travel about ``z dt / 2 > D(z)`` and
    lower the barrier by up to ``beta U dt^2 / 8`` at each stop. ``w_stop >= -U`` (full braking
    over a step travels no more than D, docs/braking_barrier.md (B11)); the max with -U only
    guards the last bit."""
    bound = (braking_distance(z, accel_limit, kappa_low, beta) - phi1_low * z) / phi2_up
    return max(min(-r * z, bound), -accel_limit)


# ------------------------------------------------------------------------------- (B3)
@njit(cache=True)
def pair_barrier(pax, pay, vax, vay, ua, pbx, pby, vbx, vby, ub, ds, kappa_low, beta, grid):
    """``H = max_e h_e`` of (B3) over the grid's directions e (from robot a towards robot b), and
    the index of the first maximiser::

        h_e = e^T (p_b - p_a) - Ds - B_a(e, v_a) - B_b(-e, v_b),
        B_k(e, v) = sum_m |e_m| D_k(sign(e_m) v_m)

    With ``e_m = e_m^+ - e_m^-`` each axis contributes ``c+_m e_m^+ - c-_m e_m^-``, where
    ``c+_m = dp_m - D_a(v_a,m) - D_b(-v_b,m)`` and ``c-_m = dp_m + D_a(-v_a,m) + D_b(v_b,m)``.
    The same arguments in the same order give the same bits: how both robots of a pair agree."""
    dx = pbx - pax
    dy = pby - pay
    cpx = (
        dx
        - braking_distance(vax, ua, kappa_low, beta)
        - braking_distance(-vbx, ub, kappa_low, beta)
    )
    cnx = (
        dx
        + braking_distance(-vax, ua, kappa_low, beta)
        + braking_distance(vbx, ub, kappa_low, beta)
    )
    cpy = (
        dy
        - braking_distance(vay, ua, kappa_low, beta)
        - braking_distance(-vby, ub, kappa_low, beta)
    )
    cny = (
        dy
        + braking_distance(-vay, ua, kappa_low, beta)
        + braking_distance(vby, ub, kappa_low, beta)
    )
    best = -np.inf
    index = 0
    for k in range(grid.shape[0]):
        ex = grid[k, 0]
        ey = grid[k, 1]
        h = (
            (cpx * max(ex, 0.0) - cnx * max(-ex, 0.0))
            + (cpy * max(ey, 0.0) - cny * max(-ey, 0.0))
            - ds
        )
        if h > best:
            best = h
            index = k
    return best, index


@njit(cache=True)
def pair_barrier_e(pax, pay, vax, vay, ua, pbx, pby, vbx, vby, ub, ex, ey, ds, kappa_low, beta):
    """``h_e`` of (B3) for one given unit direction e (from a towards b), written out as in the
    definition; ``pair_barrier``'s maximum over the grid is this at its maximiser."""
    sx = 1.0 if ex > 0.0 else -1.0
    sy = 1.0 if ey > 0.0 else -1.0
    travel_a = abs(ex) * braking_distance(sx * vax, ua, kappa_low, beta) + abs(ey) * (
        braking_distance(sy * vay, ua, kappa_low, beta)
    )
    travel_b = abs(ex) * braking_distance(-sx * vbx, ub, kappa_low, beta) + abs(ey) * (
        braking_distance(-sy * vby, ub, kappa_low, beta)
    )
    return ex * (pbx - pax) + ey * (pby - pay) - ds - travel_a - travel_b


# ------------------------------------------------------------------------------- (B4)-(B7)
@njit(cache=True)
def receding_credit(y, accel_limit, r, phi1_up, phi2_low, dt):
    """(B11) the receding credit of one axis receding at ``y >= 0``: an input that brakes the
    receding motion at most to rest within the step (the guard) and at most at U keeps the robot
    receding by at least ``phi1(kappa_up) y - phi2(kappa_low) min(U, r y)`` over the step, for
    every kappa in range; the credit is that divided by dt (``0 <= credit <= y``, the continuous
    credit)."""
    return (phi1_up * y - phi2_low * min(accel_limit, r * y)) / dt


@njit(cache=True)
def own_terms(ex, ey, vx, vy, accel_limit, kappa_low, beta, r, phi1_up, phi2_low, dt):
    """One robot's terms of (B4)-(B7) along its own direction e (towards its partner).

    With ``z_m = sign(e_m) v_m`` the approach speeds and the FAST axes those with
    ``z_m > z_s = U / r`` (B11)::

        a = e * D'(z)   (componentwise, fast axes; 0 elsewhere)
        c = U sum_m |e_m| D'(z_m)   (fast axes: the robot's approach authority)
        P = sum_m |e_m| credit(max(-z_m, 0))   (receding credit, B11)

    so that the robust bound (B5) of its contribution to ``h_e'`` is ``P - a^T u - beta c``.
    ``guard_x``, ``guard_y``: the axes with ``e_m != 0`` that are not fast (guarded near the zero
    set). Returns ``(a_x, a_y, c, P, guard_x, guard_y)``."""
    U = accel_limit
    zx = vx if ex > 0.0 else -vx
    zy = vy if ey > 0.0 else -vy
    fast_x = zx * r > U
    fast_y = zy * r > U
    slope_x = braking_distance_slope(zx, U, kappa_low, beta) if fast_x else 0.0
    slope_y = braking_distance_slope(zy, U, kappa_low, beta) if fast_y else 0.0
    c = U * (abs(ex) * slope_x + abs(ey) * slope_y)
    credit = abs(ex) * receding_credit(max(-zx, 0.0), U, r, phi1_up, phi2_low, dt) + abs(ey) * (
        receding_credit(max(-zy, 0.0), U, r, phi1_up, phi2_low, dt)
    )
    return (
        ex * slope_x,
        ey * slope_y,
        c,
        credit,
        ex != 0.0 and not fast_x,
        ey != 0.0 and not fast_y,
    )


@njit(cache=True)
def pair_row(
    i_first,
    pix,
    piy,
    vix,
    viy,
    ui,
    pjx,
    pjy,
    vjx,
    vjy,
    uj,
    kind,
    ds,
    gamma,
    kappa_low,
    beta,
    theta,
    r,
    phi1_up,
    phi2_low,
    dt,
    band,
    grid,
):
    """Robot i's row of the pair (i, j) (B3)-(B7), (B9), with its guard flags (B11).

    The pair is evaluated in canonical order: robot "a" is i when ``i_first`` (the caller passes
    ``id_i < id_j`` for a cooperating partner, True for a dead or faulted one), so i and j compute
    bit-identical ``H``, direction, budget and shares from the same state. With e the maximiser
    (from a to b) and each robot's ``own_terms`` along its own direction (e for a, -e for b)::

        s_a = c_a / (c_a + c_b)   (1/2 if both are 0; 1 against a partner that does not cooperate)
        Q   = max(gamma H + P_a + P_b, -theta (1 - beta) C)
        row of robot k:  a_k^T u_k <= s_k Q - beta c_k        (i.e. its bound (B5) >= -s_k Q)

    with ``C = c_a + c_b`` for a cooperating pair, ``C = c_a`` otherwise. ``kind``: COOPERATING,
    DEAD (B9: v_j = 0 whatever is reported, share 1), FAULTED (share 1, j's reported velocity; j is
    braked fully by the world, u_j = -U_j sign(v_j), so its own bound is >= its credit and needs
    no row). Returns ``(H, a_x, a_y, b, share, Q, reserve, e_x, e_y, guard_upper_x, guard_lower_x,
    guard_upper_y, guard_lower_y)``, e from i towards j, guards only while ``H < band``."""
    if kind == DEAD:
        vjx = 0.0
        vjy = 0.0
    if i_first:
        pax, pay, vax, vay, ua = pix, piy, vix, viy, ui
        pbx, pby, vbx, vby, ub = pjx, pjy, vjx, vjy, uj
    else:
        pax, pay, vax, vay, ua = pjx, pjy, vjx, vjy, uj
        pbx, pby, vbx, vby, ub = pix, piy, vix, viy, ui
    h, k = pair_barrier(pax, pay, vax, vay, ua, pbx, pby, vbx, vby, ub, ds, kappa_low, beta, grid)
    ex = grid[k, 0]
    ey = grid[k, 1]
    aax, aay, ca, pa, gax, gay = own_terms(
        ex, ey, vax, vay, ua, kappa_low, beta, r, phi1_up, phi2_low, dt
    )
    abx, aby, cb, pb, gbx, gby = own_terms(
        -ex, -ey, vbx, vby, ub, kappa_low, beta, r, phi1_up, phi2_low, dt
    )
    if kind != COOPERATING:
        share_a = 1.0
        reserve = (1.0 - beta) * ca
    else:
        share_a = ca / (ca + cb) if ca + cb > 0.0 else 0.5
        reserve = (1.0 - beta) * (ca + cb)
    q = max(gamma * h + pa + pb, -theta * reserve)
    near = h < band
    if i_first:
        rx, ry, b, share, ix, iy, gx, gy = (
            aax,
            aay,
            share_a * q - beta * ca,
            share_a,
            ex,
            ey,
            gax,
            gay,
        )
    else:
        share = 1.0 - share_a
        rx, ry, b, ix, iy, gx, gy = abx, aby, share * q - beta * cb, -ex, -ey, gbx, gby
    gx = gx and near
    gy = gy and near
    return (
        h,
        rx,
        ry,
        b,
        share,
        q,
        reserve,
        ix,
        iy,
        gx and ix > 0.0,
        gx and ix < 0.0,
        gy and iy > 0.0,
        gy and iy < 0.0,
    )


# ------------------------------------------------------------------------------- (B8)
@njit(cache=True)
def wall_axis(p, v, size, radius, accel_limit, gamma, kappa_low, beta, theta, r, band):
    """Wall barriers (B8) of one axis and its row, keeping eq:const1's margin 1.1 r0::

        h_lo = (p - 1.1 r0) - D(-v),    h_hi = (L - 1.1 r0 - p) - D(v)

    Only the wall being approached (``sigma = sign v``, ``z = |v|``) can give a row: with
    ``D'(z)`` counted on a fast axis (``z > U / r``, else 0) and ``c = U D'(z)``::

        sigma D'(z) u <= max(gamma h_sigma, -theta (1 - beta) c) - beta c

    (the wall being left has ``h' = |v| >= 0`` and needs none). Guards (B11): a wall with
    ``h < band`` that the axis approaches at most at ``U / r``. Returns ``(h_lo, h_hi, a, b,
    guard_upper, guard_lower)``: the row ``a u <= b``, the guards ``u <= -r v`` (upper wall) and
    ``u >= -r v`` (lower wall)."""
    margin = PLAYGROUND_MARGIN * radius
    h_lo = (p - margin) - braking_distance(-v, accel_limit, kappa_low, beta)
    h_hi = (size - margin - p) - braking_distance(v, accel_limit, kappa_low, beta)
    up = v >= 0.0
    z = abs(v)
    fast = z * r > accel_limit
    slope = braking_distance_slope(z, accel_limit, kappa_low, beta) if fast else 0.0
    c = accel_limit * slope
    q = max(gamma * (h_hi if up else h_lo), -theta * (1.0 - beta) * c)
    return (
        h_lo,
        h_hi,
        slope if up else -slope,
        q - beta * c,
        h_hi < band and v * r <= accel_limit,
        h_lo < band and -v * r <= accel_limit,
    )


# ------------------------------------------------------------------------------- one step
@njit(cache=True, error_model='numpy')
def step_rows(i, ids, kinematics, masks, constants, grid, u0, u1, values, indices, flags):
    """Every row of robot i's QP in the braking family at this step, into the row buffers
    (``qp.RowBuffers``' blocks values, indices, flags): walls (B8) in slots 0-1, velocity
    (eq:third-const, ``barriers.velocity_axis``) in 2-3, the pair or obstacle row (B7, B9) of the
    k-th other robot in 4 + k, and the guards (B11) of all of them in the last 4 slots (x upper,
    x lower, y upper, y lower: ``u_m <= high_m + slack`` and ``u_m >= low_m - slack``); then
    ``qp.prepare_rows`` and ``qp.pairs_in_qp`` (guards not among them). Every other robot gets
    its row (the redundancy filter of prepare_rows drops those that cannot bind). The crowd comes
    as ``Crowd.arrays``, the player's constants in the order of ``controller.Player``. Returns
    ``(h1_x, h1_y, h3_x, h3_y, h2_min, h4_min, rows built, rows kept, worst, pairs kept, low_x,
    high_x, low_y, high_y)``: h1 the smaller wall barrier per axis, h2_min over every cooperating
    robot, h4_min over every dead or faulted one (inf if none); low/high the exact guards of
    ``guard_bounds`` (-inf / inf where off): the slack only keeps an axis guarded from both sides
    a non-empty interval for OSQP, and the applied input is clipped to ``[low, high]``
    (``guarded``), so a held axis does not creep."""
    x, y, vx, vy, accel_limits = kinematics
    obstacle, faulted = masks
    accel_limit, speed_limit, width, length, radius, ds, gamma_playground = constants[:7]
    gamma_collision, gamma_velocity, kappa_low, beta, theta, r, phi1_up = constants[7:14]
    phi2_low, dt, phi1_low, phi2_up, band, slack = constants[14:20]
    ax, ay, b, out_ax, out_ay, out_b, pair_h, pair_out_h = values
    slots, out_slots, pair_index, pair_out_ids = indices
    kept, pair_out_obstacle = flags
    px, py, pvx, pvy = x[i], y[i], vx[i], vy[i]
    U = accel_limit
    hx_lo, hx_hi, a1x, b1x, gux, glx = wall_axis(
        px, pvx, width, radius, U, gamma_playground, kappa_low, beta, theta, r, band
    )
    hy_lo, hy_hi, a1y, b1y, guy, gly = wall_axis(
        py, pvy, length, radius, U, gamma_playground, kappa_low, beta, theta, r, band
    )
    h3x, a3x, b3x = velocity_axis(pvx, speed_limit, gamma_velocity, kappa_low)
    h3y, a3y, b3y = velocity_axis(pvy, speed_limit, gamma_velocity, kappa_low)
    slots[0], ax[0], ay[0], b[0] = 0, a1x, 0.0, b1x
    slots[1], ax[1], ay[1], b[1] = 1, 0.0, a1y, b1y
    slots[2], ax[2], ay[2], b[2] = 2, a3x, 0.0, b3x
    slots[3], ax[3], ay[3], b[3] = 3, 0.0, a3y, b3y
    n = 4
    h2_min = np.inf
    h4_min = np.inf
    for j in range(len(x)):
        if j == i:
            continue
        kind = DEAD if obstacle[j] else (FAULTED if faulted[j] else COOPERATING)
        i_first = kind != COOPERATING or ids[i] < ids[j]
        h, rx, ry, rb, _, _, _, _, _, gxu, gxl, gyu, gyl = pair_row(
            i_first,
            px,
            py,
            pvx,
            pvy,
            U,
            x[j],
            y[j],
            vx[j],
            vy[j],
            accel_limits[j],
            kind,
            ds,
            gamma_collision,
            kappa_low,
            beta,
            theta,
            r,
            phi1_up,
            phi2_low,
            dt,
            band,
            grid,
        )
        if kind == COOPERATING:
            h2_min = min(h2_min, h)
        else:
            h4_min = min(h4_min, h)
        gux = gux or gxu
        glx = glx or gxl
        guy = guy or gyu
        gly = gly or gyl
        slots[n], ax[n], ay[n], b[n] = 4 + j - (1 if j > i else 0), rx, ry, rb
        pair_index[n - 4], pair_h[n - 4] = j, h
        n += 1
    pair_rows_end = n
    low_x, high_x = guard_bounds(pvx, U, glx, gux, kappa_low, beta, r, phi1_low, phi2_up)
    low_y, high_y = guard_bounds(pvy, U, gly, guy, kappa_low, beta, r, phi1_low, phi2_up)
    base = 4 + len(x) - 1
    for g, on, gx, gy, gb in (
        (0, gux, 1.0, 0.0, high_x + slack),
        (1, glx, -1.0, 0.0, -low_x + slack),
        (2, guy, 0.0, 1.0, high_y + slack),
        (3, gly, 0.0, -1.0, -low_y + slack),
    ):
        if on:
            slots[n], ax[n], ay[n], b[n] = base + g, gx, gy, gb
            n += 1
    k, worst = prepare_rows(
        slots, ax, ay, b, n, accel_limit, u0, u1, kept, out_slots, out_ax, out_ay, out_b
    )
    m = pairs_in_qp(
        kept, pair_rows_end, pair_index, pair_h, ids, obstacle, faulted, pair_out_ids, pair_out_h,
        pair_out_obstacle,
    )  # fmt: skip
    return (
        min(hx_lo, hx_hi),
        min(hy_lo, hy_hi),
        h3x,
        h3y,
        h2_min,
        h4_min,
        n,
        k,
        worst,
        m,
        low_x,
        high_x,
        low_y,
        high_y,
    )


@njit(cache=True)
def guard_bounds(v, accel_limit, lower, upper, kappa_low, beta, r, phi1_low, phi2_up):
    """(B11) the exact guards ``low <= u <= high`` of one axis moving at v, from the flags of
    ``pair_row`` and ``wall_axis`` (``upper``: a partner on the + side is guarded, ``lower``: on
    the - side). Towards a partner the axis approaches (``z = |v| > 0``) the guard is
    ``slow_stop``; away from one (or at rest) it is ``-r v``: brake the receding motion at most to
    rest. Guarded from both sides with ``slow_stop`` asking for more than ``-r v`` (braking
    through rest would approach the partner behind), both are ``-r v``, the stop at the step's
    end. -inf / inf where off."""
    stop = -r * v
    high = np.inf
    low = -np.inf
    if upper:
        high = (
            slow_stop(v, accel_limit, kappa_low, beta, r, phi1_low, phi2_up) if v > 0.0 else stop
        )
    if lower:
        low = (
            -slow_stop(-v, accel_limit, kappa_low, beta, r, phi1_low, phi2_up) if v < 0.0 else stop
        )
    if low > high:
        low = stop
        high = stop
    return low, high


@njit(cache=True)
def guarded(u, low, high):
    """(B11) an axis' input clipped to its exact guards ``[low, high]`` of ``step_rows``. This
    only ever brakes more (every row with a coefficient on a guarded axis has the sign of its
    velocity or cannot bind there), so the clipped input meets every row the QP's answer met."""
    return min(max(u, low), high)


@njit(cache=True)
def backup_braking(vx, vy, accel_limit, low_x, high_x, low_y, high_y):
    """The sampled-data backup of (B6)/(B11): full braking ``-U sign(v_m)`` on each axis, clipped
    to its exact guards (``step_rows``' low/high). It meets every wall, pair, obstacle and guard
    row at once (full braking gives each continuous row its reserve, a guard is met by
    construction), and the velocity rows while ``h3 >= -2 U |v| / gamma``."""
    return (
        guarded(-accel_limit * np.sign(vx), low_x, high_x),
        guarded(-accel_limit * np.sign(vy), low_y, high_y),
    )


# ------------------------------------------------------------------------------- analysis
@njit(cache=True)
def crowd_walls(x, y, vx, vy, accel_limits, acts, width, length, radius, kappa_low, beta):
    """The braking family's wall barrier (B8) of C states of N robots, as the players compute it:
    ``(C, N, 2)``, per robot that acts the smaller of its two walls' barriers per axis, NaN for
    the others (``x, y, vx, vy, acts`` (C, N))."""
    C, N = x.shape
    walls = np.full((C, N, 2), np.nan)
    margin = PLAYGROUND_MARGIN * radius
    for s in range(C):
        for i in range(N):
            if not acts[s, i]:
                continue
            for m in range(2):
                p = x[s, i] if m == 0 else y[s, i]
                v = vx[s, i] if m == 0 else vy[s, i]
                size = width if m == 0 else length
                walls[s, i, m] = min(
                    (p - margin) - braking_distance(-v, accel_limits[i], kappa_low, beta),
                    (size - margin - p) - braking_distance(v, accel_limits[i], kappa_low, beta),
                )
    return walls


@njit(cache=True)
def crowd_pair(s, i, j, ids, x, y, vx, vy, accel_limits, acts, dead, ds, kappa_low, beta, grid):
    """The pair barrier H of (B3) from robot i, which acts, to robot j at state s, as the players
    compute it: the smaller id first between two that act, the partner that does not cooperate
    second (a dead one with v = 0)."""
    vjx = 0.0 if dead[s, j] else vx[s, j]
    vjy = 0.0 if dead[s, j] else vy[s, j]
    if not acts[s, j] or ids[i] < ids[j]:
        h, _ = pair_barrier(
            x[s, i], y[s, i], vx[s, i], vy[s, i], accel_limits[i],
            x[s, j], y[s, j], vjx, vjy, accel_limits[j], ds, kappa_low, beta, grid,
        )  # fmt: skip
    else:
        h, _ = pair_barrier(
            x[s, j], y[s, j], vjx, vjy, accel_limits[j],
            x[s, i], y[s, i], vx[s, i], vy[s, i], accel_limits[i], ds, kappa_low, beta, grid,
        )  # fmt: skip
    return h


@njit(cache=True)
def crowd_pairs(ids, x, y, vx, vy, accel_limits, acts, dead, ds, kappa_low, beta, grid):
    """The braking family's pair barriers of C states of N robots, as the players compute them:
    ``x, y, vx, vy`` (C, N), ``acts`` (C, N) the robots that play (PLAYING or FINISHED), ``dead``
    (C, N) the ELIMINATED ones (static: v = 0); the others acting on none are FAULT (moving, do not
    cooperate). ``(C, N, N)``: ``[s, i, j]`` the pair barrier ``crowd_pair`` for i that acts, NaN
    where i does not act and on the diagonal."""
    C, N = x.shape
    pairs = np.full((C, N, N), np.nan)
    for s in range(C):
        for i in range(N):
            if not acts[s, i]:
                continue
            for j in range(N):
                if j != i:
                    pairs[s, i, j] = crowd_pair(
                        s, i, j, ids, x, y, vx, vy, accel_limits, acts, dead, ds, kappa_low,
                        beta, grid,
                    )  # fmt: skip
    return pairs


# ------------------------------------------------------------------------------- true derivatives
def own_term_true(ex, ey, vx, vy, ux, uy, kappa, accel_limit, kappa_low, beta=BETA) -> float:
    """TRUE contribution (B4) of one robot to ``h_e'`` along eq:robot, for its own direction e
    towards the partner, its true kappa and input::

        F = sum_m |e_m| [ -z_m - D'(z_m) (sigma_m u_m - kappa z_m) ],   z_m = sigma_m v_m,
        sigma_m = sign(e_m)"""
    total = 0.0
    for e, v, u in ((ex, vx, ux), (ey, vy, uy)):
        sigma = 1.0 if e > 0.0 else -1.0
        z = sigma * v
        slope = braking_distance_slope(z, accel_limit, kappa_low, beta)
        total += abs(e) * (-z - slope * (sigma * u - kappa * z))
    return total


def pair_hdot(i_state, j_state, ex, ey, kappa_low, beta=BETA) -> float:
    """TRUE ``h_e'`` for a fixed e (from i to j) along eq:robot (B4): ``F_i + F_j`` with j's term
    along -e (``e^T (v_j - v_i)`` splits into the two ``-z`` terms). A state is ``(vx, vy, ux, uy,
    kappa, U)``."""
    return own_term_true(ex, ey, *i_state, kappa_low, beta) + own_term_true(
        -ex, -ey, *j_state, kappa_low, beta
    )


def wall_hdot(v, u, kappa, accel_limit, kappa_low, beta=BETA):
    """TRUE ``(h_lo', h_hi')`` of ``wall_axis``'s barriers along eq:robot on one axis."""
    acc = u - kappa * v
    lo = v + braking_distance_slope(-v, accel_limit, kappa_low, beta) * acc
    hi = -v - braking_distance_slope(v, accel_limit, kappa_low, beta) * acc
    return lo, hi
