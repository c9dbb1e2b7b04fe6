"""The safety QP of eq:QP on a player's persistent OSQP solvers (one per size of problem, see
``SafetyQP``), with a stated infeasibility policy.

Problem (eq:QP, with the box read as ``-U_i <= u <= U_i``)::

    min_u |u - u_n|^2   s.t.   A_i u <= b_i,   -U_i <= u_x, u_y <= U_i

Rows come grouped: playground (2, eq:first-const), velocity (2, eq:third-const), and one
row per other robot (pair eq:second-const or obstacle h_ij,4).  Each row is normalised to
``|a| = 1`` before it enters OSQP (same feasible set, better conditioning, and a slack is
then a violation measured in m/s^2 along the row normal).

Infeasibility policy
--------------------
ECBFs with gamma = 5 ignore the input bound, so the hard problem is really infeasible in
the paper's scenario (PAPER_NOTES.md).  One OSQP problem holds the decision vector
``x = [u_x, u_y, s_vel, s_play, s_coll]``: every row ``r`` of group ``g`` reads
``a_r^T u - s_g <= b_r`` and the slacks have bound rows ``0 <= s_g <= ub_g``.  The cost is
``|u - u_n|^2 + w_vel s_vel^2 + w_play s_play^2 + w_coll s_coll^2`` (one slack per group
is the worst violation in that group: an L-infinity relaxation).  Three stages differ only
in ``ub`` (switched by ``update(u=...)``, the sparsity pattern never changes):

1. all slacks fixed to 0: the paper's hard QP.  Accepted -> ``SOLVED``.
2. velocity slack free: playground and collision/obstacle rows stay hard, the velocity
   rows are relaxed with a penalty.  Accepted -> ``RELAXED``.
3. every slack free, weights ``w_coll (1e6) >> w_play (1e4) >> w_vel (1e2)``: always
   feasible (box is hard, slacks unbounded), so a ``u`` is always applied and collision
   protection degrades only as much as the input bound forces -> ``INFEASIBLE``.
4. should OSQP fail even on stage 3 (never seen), the caller's fallback input (the
   player passes maximum braking ``-U sign(v)``) is applied -> ``INFEASIBLE`` with
   ``applied = 'fallback'``.

That is ``policy = 'soft'``, the paper family's. The braking family (``braking.py``, whose hard
problem is never empty by construction, docs/braking_barrier.md (B12)) uses
``policy = 'minimax'``:

1. all slacks fixed to 0, as above. Accepted -> ``SOLVED``.
   If OSQP's answer fails the check, ``exact_qp`` solves the same hard 2-variable problem
   exactly (nearly parallel active rows, where polishing fails): if it is not empty, that is
   its optimum -> ``SOLVED`` with ``applied = 'exact'``.
2. velocity rows relaxed, as above -> ``RELAXED``.
3. the wall and collision rows (pairs, obstacles, guards) are infeasible together inside the
   box: ``minimax_violation`` finds the least achievable largest violation ``t*`` of those rows
   (an LP), they are moved out by ``t*``, and ``exact_qp`` solves that problem with the
   velocity rows hard, or without them if they cannot be met as well -> ``INFEASIBLE`` with
   ``applied = 'minimax'``: the collision and wall rows are kept as hard as the box allows,
   no row is traded against another by a weight. (Exact, not OSQP: the moved problem's feasible
   set is a sliver around the LP's point, and ADMM hit max_iter on most such problems.)
4. the caller's fallback (the braking family's backup braking) -> ``INFEASIBLE``,
   ``applied = 'fallback'``.

Exact shortcut (``shortcut_nominal=True``, default): if the box-clipped nominal input
``clip(u_n)`` already satisfies every row, it IS the optimum of eq:QP (it minimises the cost
over the box, a superset of the feasible set), so it is returned without calling OSQP
(``applied = 'nominal'``, 0 iterations).  This is most steps of a game (robots apart, no
row active).  The check uses the same normalised rows with zero tolerance.

A stage is accepted when OSQP returns ``solved`` or ``solved inaccurate``
(``osqp.SolverStatus.OSQP_SOLVED`` / ``OSQP_SOLVED_INACCURATE``) AND the rows that are
hard in that stage are violated by at most ``feas_tol`` (1e-5 m/s^2, normalised) at the
returned ``u`` -- OSQP's own answer is checked, not trusted.  Anything else
(``primal infeasible``, ``max iter reached``...) moves to the next stage.  The applied
``u`` is clipped to the box (OSQP meets it only to its tolerance; the world needs
``|u_m| <= U_i`` exactly).

OSQP settings (see ``DEFAULT_SETTINGS``)
----------------------------------------
- ``eps_abs = eps_rel = 1e-5`` and ``polishing = True``: ADMM only needs to find the right
  active set (at most 2 active rows in R^2); polishing then solves the reduced KKT system
  exactly.  eps 1e-7 without polishing often hits max_iter on these problems (measured).
- ``max_iter = 4000`` (OSQP default) as a cap; ``check_termination = 10`` (cheap problem,
  stop early).
- ``adaptive_rho = 1`` with a FIXED ``adaptive_rho_interval = 10`` iterations: interval 0
  would adapt on measured setup time, which breaks bit-for-bit determinism.  10 rather
  than OSQP's 50: on 1500 random instances (tests/test_core_qp.py) 25 and 50 left one
  feasible, nearly degenerate problem at max_iter; 10 solved all of them, with the
  same accuracy (worst |u - u_exact| 1.2e-6).  No
  ``time_limit`` (left at OSQP's default 1e10 s, never reached) for the same reason.
- ``warm_starting = True``; before each stage the solver is explicitly warm-started from
  the previous step's accepted ``(x, y)``, so an infeasible stage's diverging iterate
  never seeds the next solve.
- ``scaling = 0``: rows are already normalised; with OSQP's default Ruiz scaling
  (10 passes) the heavily weighted stage-3 problem hit max_iter on 60 % of random
  infeasible instances, with scaling off it never did (measured, 300 instances).
- ``eps_prim_inf = 1e-4`` (default): stricter detection only costs iterations; a stage
  wrongly called infeasible just moves to the next stage, whose answer is checked.
- ``rho = 0.1``, ``sigma = 1e-6``, ``alpha = 1.6``: OSQP defaults (rho 1 and 0.01, alpha
  1.0 were tried: no better).
The same sequence of inputs gives bit-identical outputs (only ``solve_time``, a wall-clock
measurement, differs).
"""

from __future__ import annotations

import copy
import functools
import time
from dataclasses import dataclass
from enum import IntEnum

import numpy as np
import osqp
import scipy.sparse as sp
from numba import njit

__all__ = [
    'POLICIES',
    'QPStatus',
    'DEFAULT_SETTINGS',
    'DEFAULT_WEIGHTS',
    'QPResult',
    'SafetyQP',
    'exact_qp',
    'minimax_violation',
    'GROUP_PLAYGROUND',
    'GROUP_VELOCITY',
    'GROUP_COLLISION',
]


class QPStatus(IntEnum):
    """Outcome of a safety QP, as Command.QP_* carries it (see the module docstring)."""

    SOLVED = 0
    RELAXED = 1
    INFEASIBLE = 2


# slack index of each row group, in x = [u_x, u_y, s_vel, s_play, s_coll]
GROUP_VELOCITY = 0
GROUP_PLAYGROUND = 1
GROUP_COLLISION = 2

DEFAULT_SETTINGS = dict(
    eps_abs=1e-5,
    eps_rel=1e-5,
    eps_prim_inf=1e-4,
    eps_dual_inf=1e-4,
    polishing=True,
    polish_refine_iter=3,
    max_iter=4000,
    check_termination=10,
    adaptive_rho=1,
    adaptive_rho_interval=10,
    warm_starting=True,
    scaling=0,
    verbose=False,
)
#: quadratic slack weights (velocity, playground, collision/obstacle)
DEFAULT_WEIGHTS = (1e2, 1e4, 1e6)

_ACCEPT = (int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE))
_INF = 1e30  # OSQP_INFTY
_UB_STAGE = (
    np.array([0.0, 0.0, 0.0]),
    np.array([_INF, 0.0, 0.0]),
    np.array([_INF, _INF, _INF]),
)
ROW_NORM_MIN = 1e-9
_NO_SLACK = np.zeros(3)  # the shortcut's slack, shared read-only
_NO_SLACK.flags.writeable = False
#: the infeasibility policies (module docstring)
POLICIES = ('soft', 'minimax')
#: policy 'minimax': the rows of stage 3 are moved out by t* plus this (m/s^2), so that the LP's
#: tolerance (HiGHS: 1e-7) does not make the moved problem empty again
MINIMAX_PAD = 1e-6


@dataclass(slots=True)
class QPResult:
    """Outcome of one safety QP.

    status: SOLVED (hard eq:QP solved), RELAXED (velocity rows relaxed, playground and
        collision rows hard), INFEASIBLE (stage 3 or fallback applied).
    u: the applied input (2,), inside the box.
    applied: 'nominal' (exact shortcut, no OSQP call) | 'qp' | 'exact' | 'velocity_relaxed' |
        'soft' | 'minimax' | 'fallback'.
    stage: 1, 2, 3 or 4 (fallback).
    iterations: ADMM iterations summed over the stages tried.
    solve_time: wall-clock seconds of the OSQP solves (measurement only).
    stage_status: OSQP status_val of every stage tried (osqp.SolverStatus values).
    slack: (3,) slack of (velocity, playground, collision) groups at the applied u.
    max_violation: max over the rows of the ORIGINAL hard problem of the normalised
        violation ``(a^T u - b)/|a|`` at the applied u (<= 0 means all satisfied).
    n_rows: rows given to OSQP after the redundancy filter (which ones: ``SafetyQP.rows.kept``
        until the next solve).
    """

    status: int
    u: np.ndarray
    applied: str
    stage: int
    iterations: int
    solve_time: float
    stage_status: tuple
    slack: np.ndarray
    max_violation: float
    n_rows: int


@njit(cache=True)
def pairs_in_qp(kept, n, pair_index, pair_h, ids, obstacle, faulted, out_ids, out_h, out_obstacle):
    """How many neighbours' pair rows 4..n-1 (crowd index pair_index, barrier value pair_h, by
    row - 4) were kept for the QP; their ids, h and is_obstacle written to out_*, in row order.
    Rows from n on are no neighbour's (the braking family's guards)."""
    m = 0
    for r in range(4, n):
        if kept[r]:
            j = pair_index[r - 4]
            out_ids[m] = ids[j]
            out_h[m] = pair_h[r - 4]
            out_obstacle[m] = obstacle[j] or faulted[j]
            m += 1
    return m


@njit(cache=True, error_model='numpy')
def prepare_rows(slots, ax, ay, b, n, accel_limit, u0, u1, kept, out_slots, out_ax, out_ay, out_b):
    """Of the rows ``ax u_x + ay u_y <= b`` [0, n), keep those not redundant over the box
    (``barriers.redundant_rows``) nor NaN, normalised to ``|a| = 1`` (a degenerate row,
    ``|a| < 1e-9``, keeps ``a = 0`` and its raw b: violated by any u when b < 0).  Writes the
    kept mask and the kept rows (their slots, ``a/|a|``, ``b/|a|``); returns ``(k, worst)``:
    how many were kept and their largest violation ``a . u - b`` at ``u = (u0, u1)``
    (-inf for none, NaN if one is NaN)."""
    k = 0
    worst = -np.inf
    for r in range(n):
        a0, a1, br = ax[r], ay[r], b[r]
        if br >= accel_limit * (np.abs(a0) + np.abs(a1)) or np.isnan(br):
            kept[r] = False
            continue
        kept[r] = True
        norm = np.sqrt(a0 * a0 + a1 * a1)
        if norm < ROW_NORM_MIN:
            nx, ny, nb = 0.0, 0.0, br
        else:
            nx, ny, nb = a0 / norm, a1 / norm, br / norm
        out_slots[k], out_ax[k], out_ay[k], out_b[k] = slots[r], nx, ny, nb
        violation = nx * u0 + ny * u1 - nb
        if violation > worst or np.isnan(violation):
            worst = violation
        k += 1
    return k, worst


@njit(cache=True)
def collision_rows(out_slots, k):
    """How many of the k kept rows are collision rows (slot >= 4): the layout to use."""
    m = 0
    for r in range(k):
        if out_slots[r] >= 4:
            m += 1
    return m


@njit(cache=True)
def place_rows(
    out_slots, out_ax, out_ay, out_b, k, a, b, keep, place, A_data, uy0, upper, y_ws, R, y_start
):
    """The k kept rows into a layout of C = len(b) rows: own rows at their slot, collision rows
    from 4 on in order (``place``, one per kept row); unused rows a = 0, b = inf. Fills the u
    columns of A_data (u_x from 0, u_y from uy0), the upper bounds of the C rows, and the dual
    warm start ``y_start`` from ``y_ws`` (by slot, then its last 5: box and slack rows)."""
    C = len(b)
    a[:] = 0.0
    b[:] = _INF
    keep[:] = False
    y_start[:] = 0.0
    c = 4
    for r in range(k):
        slot = out_slots[r]
        if slot >= 4:
            p = c
            c += 1
        else:
            p = slot
        place[r] = p
        a[p, 0], a[p, 1], b[p] = out_ax[r], out_ay[r], out_b[r]
        keep[p] = True
        y_start[p] = y_ws[slot]
    for j in range(5):
        y_start[C + j] = y_ws[R + j]
    for p in range(C):
        A_data[p] = a[p, 0]
        A_data[uy0 + p] = a[p, 1]
        upper[p] = b[p]


@njit(cache=True)
def clip_box(v, U):
    """np.clip(v, -U, U) of a scalar (NaN stays NaN)."""
    if v < -U:
        return -U
    if v > U:
        return U
    return v


@njit(cache=True)
def worst_hard_row(a, b, keep, group, stage_ub, u0, u1):
    """Largest violation ``a . u - b`` at u of the kept rows that are hard in a stage (their
    group's slack bound 0); -inf for none."""
    worst = -np.inf
    for p in range(len(b)):
        if keep[p] and stage_ub[group[p]] == 0.0:
            v = a[p, 0] * u0 + a[p, 1] * u1 - b[p]
            if v > worst or np.isnan(v):
                worst = v
    return worst


@njit(cache=True)
def duals_by_slot(y, place, out_slots, k, R, C):
    """OSQP's duals y of a layout, by slot (R, then its 5 box and slack rows); 0 for rows not
    in the problem."""
    y_ws = np.zeros(R + 5)
    for r in range(k):
        y_ws[out_slots[r]] = y[place[r]]
    for j in range(5):
        y_ws[R + j] = y[C + j]
    return y_ws


@njit(cache=True)
def slack_and_violation(a, b, keep, group, u0, u1):
    """(slack of each group (3,), the largest violation): at u, every kept row's violation
    ``a . u - b``; a group's slack is its largest violation, at least 0 (0 for a group with no
    kept row); the largest over every kept row, -inf for none."""
    slack = np.zeros(3)
    worst = -np.inf
    for p in range(len(b)):
        if keep[p]:
            v = a[p, 0] * u0 + a[p, 1] * u1 - b[p]
            g = group[p]
            if v > slack[g]:
                slack[g] = v
            if v > worst or np.isnan(v):
                worst = v
    return slack, worst


_NO_PAIRS = (np.zeros(0, np.int64), np.zeros(0), np.zeros(0, np.bool_))
for _a in _NO_PAIRS:
    _a.flags.writeable = False


class RowBuffers:
    """Work arrays for up to R rows, reused at every step: the rows as built (slots, ax, ay, b),
    the kept mask, the kept rows normalised (out_*), each pair row's neighbour (pair_index, by
    row - 4) and barrier value (pair_h), and the pairs kept for the QP (pair_out_*).

    They live in three blocks (``values``, ``indices``, ``flags``; the named arrays are views of
    their rows) because a compiled call costs about 80 ns per array argument: the step kernels
    take the three blocks, not eleven arrays."""

    def __init__(self, R: int):
        self.values = np.zeros((8, R))
        self.indices = np.zeros((4, R), dtype=np.int64)
        self.flags = np.zeros((2, R), dtype=np.bool_)
        self.ax, self.ay, self.b, self.out_ax, self.out_ay, self.out_b = self.values[:6]
        self.pair_h, self.pair_out_h = self.values[6:]
        self.slots, self.out_slots, self.pair_index, self.pair_out_ids = self.indices
        self.kept, self.pair_out_obstacle = self.flags
        self.blocks = (self.values, self.indices, self.flags)  # what the step kernels take

    def prepare(self, n: int, accel_limit: float, u_c) -> tuple[int, float]:
        return prepare_rows(
            self.slots,
            self.ax,
            self.ay,
            self.b,
            n,
            accel_limit,
            float(u_c[0]),
            float(u_c[1]),
            self.kept,
            self.out_slots,
            self.out_ax,
            self.out_ay,
            self.out_b,
        )

    def pairs(self, m: int) -> tuple:
        """(ids, h, is_obstacle) of the m pairs a step kernel kept for the QP, as new arrays (the
        buffers are overwritten at the next step); none: shared read-only empty arrays (most
        acts keep no pair row, and three new arrays cost about 1 us)."""
        if m == 0:
            return _NO_PAIRS
        return (
            self.pair_out_ids[:m].copy(),
            self.pair_out_h[:m].copy(),
            self.pair_out_obstacle[:m].copy(),
        )


@functools.cache
def _pattern(cap: int, weights: tuple) -> tuple:
    """(group, A, P) of a problem with room for ``cap`` collision rows (see ``_Layout``), made
    once per size and shared read-only by every player's solver of that size: scipy's sparse
    constructors cost about 0.5 ms a problem, and each of 456 players sets up a few."""
    C = 4 + cap  # constraint rows before the box
    group = np.full(C, GROUP_COLLISION)
    group[0:2] = GROUP_PLAYGROUND
    group[2:4] = GROUP_VELOCITY
    # --- constraint matrix pattern (CSC, column by column) ---
    # col 0 (u_x): rows 0..C-1 and box row C; col 1 (u_y): rows 0..C-1 and C+1;
    # col 2+g (slack g): its group's rows and slack bound row C+2+g.
    rows, cols, vals = [], [], []
    for c in (0, 1):
        rows += list(range(C)) + [C + c]
        cols += [c] * (C + 1)
        vals += [1.0] * (C + 1)  # placeholders (non-zero so no entry is dropped)
    for g in range(3):
        rr = list(np.flatnonzero(group == g)) + [C + 2 + g]
        rows += rr
        cols += [2 + g] * len(rr)
        vals += [-1.0] * (len(rr) - 1) + [1.0]
    A = sp.csc_matrix((vals, (rows, cols)), shape=(C + 5, 5))
    A.sort_indices()
    assert A.nnz == len(vals)
    P = sp.csc_matrix(sp.diags(np.concatenate([[1.0, 1.0], np.asarray(weights, float)])))
    for array in (group, A.data, A.indices, A.indptr, P.data, P.indices, P.indptr):
        array.flags.writeable = False
    return group, A, P


class _Layout:
    """One OSQP problem of eq:QP with room for ``cap`` collision rows: rows 0-3 the own rows
    (playground x/y, velocity x/y), 4 .. 4+cap-1 the collision rows, then the two box rows and
    the three slack bound rows. A row not in use has zero coefficients and an infinite upper
    bound, so it takes no part in ADMM (its dual stays 0)."""

    def __init__(self, cap: int, accel_limit: float, weights, settings: dict):
        group, A, P = _pattern(cap, tuple(weights))
        self.group = group
        C = len(group)
        # A's values; place_rows writes the u columns each solve (column 0 holds rows 0..C-1,
        # then its box row; column 1 the same from C + 1), the rest never changes
        self.A_data = A.data.copy()
        self.uy0 = C + 1
        self.q = np.zeros(5)
        lower = np.full(C + 5, -_INF)
        lower[C : C + 2] = -accel_limit
        lower[C + 2 :] = 0.0
        self.upper = np.full(C + 5, _INF)
        self.upper[C : C + 2] = accel_limit
        self.upper[C + 2 :] = 0.0
        self.osqp = osqp.OSQP(algebra='builtin')  # named: probing for others costs 0.1 ms
        # shallow copies: osqp keeps the matrices it is given, and its public update(Ax=...)
        # rebinds their values (the shared arrays stay the pattern's)
        self.osqp.setup(copy.copy(P), self.q, copy.copy(A), lower, self.upper, **settings)
        # osqp.OSQP's update() and solve() add about 20 us of Python a call (a derivative cache,
        # an info namespace of every field): its extension solver is called directly, with the
        # same C calls (bounds are <= OSQP_INFTY already; tests/test_core_qp.py checks that the
        # answers are those of the public methods, bit for bit).
        self.solver = self.osqp._solver
        # this solve's rows (place_rows): a, b, which are in use, where each kept row went
        self.a = np.zeros((C, 2))
        self.b = np.full(C, _INF)
        self.keep = np.zeros(C, dtype=np.bool_)
        self.place = np.zeros(C, dtype=np.int64)
        self.y_start = np.zeros(C + 5)


class SafetyQP:
    """The safety QP of one player: ``solve()`` / ``solve_prepared()`` each step.

    Rows come in slots: 0-1 playground x/y, 2-3 velocity x/y, 4 .. n_rows_max-1 one per pair,
    obstacle or guard. OSQP sees only the rows kept by the redundancy filter: each problem is
    one of a few persistent solvers, with room for 0, 1, 2, 4, 8, ... collision rows (the
    smallest that holds them), set up on first use and then only updated. Its cost grows with
    the rows kept, not with the number of robots (a solver with a row for every robot took
    0.4 ms a solve at 456 robots, against 0.1 ms).  Warm starts are kept by slot, so a
    neighbour's row starts from its own dual whatever problem it lands in.
    """

    def __init__(
        self,
        accel_limit: float,
        n_rows_max: int,
        settings: dict | None = None,
        weights=DEFAULT_WEIGHTS,
        feas_tol: float = 1e-5,
        shortcut_nominal: bool = True,
        policy: str = 'soft',
    ):
        if n_rows_max < 4:
            raise ValueError(f'n_rows_max = {n_rows_max}: needs at least the 4 own rows')
        if policy not in POLICIES:
            raise ValueError(
                f'policy = {policy!r}: must be one of {", ".join(map(repr, POLICIES))}'
            )
        self.policy = policy
        self.U = float(accel_limit)
        self.R = int(n_rows_max)
        self.feas_tol = float(feas_tol)
        self.shortcut_nominal = bool(shortcut_nominal)
        self.settings = dict(DEFAULT_SETTINGS)
        if settings:
            self.settings.update(settings)
        self.weights = weights
        self._layouts = {}  # collision-row room -> _Layout
        R = self.R
        self._x_ws = np.zeros(5)
        self._y_ws = np.zeros(R + 5)  # by slot, then the box and slack rows
        self.rows = RowBuffers(R)

    def _layout(self, n_collision: int) -> _Layout:
        cap = 0 if n_collision == 0 else min(1 << (n_collision - 1).bit_length(), self.R - 4)
        layout = self._layouts.get(cap)
        if layout is None:
            layout = self._layouts[cap] = _Layout(cap, self.U, self.weights, self.settings)
        return layout

    # ------------------------------------------------------------------------------
    def solve(self, u_nominal, A, b, fallback_u=None) -> QPResult:
        """Solve eq:QP for rows ``A (k, 2)``, ``b (k,)`` in slots 0..k-1 (k <= R; rows
        with ``b = inf`` are unused)."""
        A = np.asarray(A, dtype=float).reshape(-1, 2)
        n = A.shape[0]
        if n > self.R:
            raise ValueError(f'{n} rows given but the solver was sized for {self.R}')
        rows = self.rows
        rows.slots[:n] = np.arange(n)
        rows.ax[:n], rows.ay[:n] = A[:, 0], A[:, 1]
        rows.b[:n] = np.asarray(b, dtype=float)
        u_c = np.clip(np.asarray(u_nominal, dtype=float), -self.U, self.U)
        k, worst = rows.prepare(n, self.U, u_c)
        return self.solve_prepared(u_nominal, u_c, n, k, worst, fallback_u)

    def solve_prepared(self, u_nominal, u_c, n, k, worst, fallback_u=None) -> QPResult:
        """Solve eq:QP once ``self.rows`` holds n rows, k of them kept and normalised by
        ``prepare_rows`` (worst: their largest violation at the clipped nominal u_c).  The
        common case, u_c satisfying every kept row, costs nothing more."""
        R, U = self.R, self.U
        rows = self.rows
        if self.shortcut_nominal and worst <= 0.0:
            self._x_ws, self._y_ws = u_c, None  # the next OSQP call starts from here, duals 0
            # positional, in the order of the fields (status, u, applied, stage, iterations,
            # solve_time, stage_status, slack, max_violation, n_rows): keywords cost 0.3 us
            return QPResult(QPStatus.SOLVED, u_c, 'nominal', 1, 0, 0.0, (), _NO_SLACK, worst, k)
        un = np.asarray(u_nominal, dtype=float)
        lay = self._layout(collision_rows(rows.out_slots, k))
        C = len(lay.group)
        if len(self._x_ws) == 2:  # the last answer came from the shortcut or the fallback
            self._x_ws = np.concatenate([self._x_ws, np.zeros(3)])
            self._y_ws = np.zeros(R + 5)
        # every stage starts from the last accepted answer (stages tried here accept nothing)
        an, bn, keep, group, ubounds = lay.a, lay.b, lay.keep, lay.group, lay.upper
        place_rows(
            *(rows.out_slots, rows.out_ax, rows.out_ay, rows.out_b, k),
            *(an, bn, keep, lay.place, lay.A_data, lay.uy0, ubounds, self._y_ws, R, lay.y_start),
        )
        lay.q[0] = -un[0]
        lay.q[1] = -un[1]
        s = lay.solver
        iters = 0
        t_solve = 0.0
        stage_status = []
        x_acc = None
        stage_acc = 0
        applied = None
        for stage in (1, 2, 3):
            if stage == 3 and self.policy == 'minimax':
                break
            ubounds[C + 2 :] = _UB_STAGE[stage - 1]
            if stage == 1:  # one update for this step's data and the first stage's bounds
                s.update_data_vec(lay.q, None, ubounds)
                s.update_data_mat(None, None, lay.A_data, None)
            else:
                s.update_data_vec(None, None, ubounds)
            s.warm_start(self._x_ws, lay.y_start)
            t0 = time.perf_counter()
            s.solve()
            t_solve += time.perf_counter() - t0
            info = s.info
            iters += int(info.iter)
            st = int(info.status_val)
            stage_status.append(st)
            if st in _ACCEPT:
                solution = s.solution
                x = np.array(solution.x, dtype=float)
                worst = worst_hard_row(
                    an, bn, keep, group, _UB_STAGE[stage - 1], clip_box(x[0], U), clip_box(x[1], U)
                )
                if worst <= self.feas_tol:
                    x_acc = x
                    self._x_ws = x.copy()
                    self._y_ws = duals_by_slot(solution.y, lay.place, rows.out_slots, k, R, C)
                    stage_acc = stage
                    break
            if stage == 1 and self.policy == 'minimax':
                u_exact = exact_qp(un, an[keep], bn[keep], U)
                if u_exact is not None:
                    x_acc, stage_acc, applied = u_exact, 1, 'exact'
                    self._x_ws, self._y_ws = u_exact, None
                    break
        if x_acc is None and self.policy == 'minimax':
            # stage 3 of policy 'minimax': walls and collision rows moved out by t*, solved
            # exactly (the moved set is a sliver around the LP's point, where ADMM hits max_iter)
            moved = keep & (group != GROUP_VELOCITY)
            velocity = keep & (group == GROUP_VELOCITY)
            t_star = minimax_violation(an[moved], bn[moved], U)
            a_moved, b_moved = an[moved], bn[moved] + t_star + MINIMAX_PAD
            u_mm = exact_qp(
                un, np.vstack([a_moved, an[velocity]]), np.concatenate([b_moved, bn[velocity]]), U
            )
            if u_mm is None:  # the velocity rows cannot be met as well: they give way
                u_mm = exact_qp(un, a_moved, b_moved, U)
            if u_mm is not None:
                x_acc, stage_acc, applied = u_mm, 3, 'minimax'
                self._x_ws, self._y_ws = u_mm, None
        if x_acc is not None:
            u_app = np.array([clip_box(x_acc[0], U), clip_box(x_acc[1], U)])  # np.clip: 2 us
            applied = applied or ('qp', 'velocity_relaxed', 'soft')[stage_acc - 1]
            status = (QPStatus.SOLVED, QPStatus.RELAXED, QPStatus.INFEASIBLE)[stage_acc - 1]
        else:
            stage_acc = 4
            if fallback_u is None:
                fallback_u = un
            u_app = np.clip(np.asarray(fallback_u, dtype=float), -U, U)
            applied = 'fallback'
            status = QPStatus.INFEASIBLE
            self._x_ws, self._y_ws = u_app, None
        slack, max_violation = slack_and_violation(an, bn, keep, group, u_app[0], u_app[1])
        return QPResult(
            status=status,
            u=u_app,
            applied=applied,
            stage=stage_acc,
            iterations=iters,
            solve_time=t_solve,
            stage_status=tuple(stage_status),
            slack=slack,
            max_violation=max_violation,
            n_rows=k,
        )


def exact_qp(u_nominal, A, b, accel_limit, tol: float = 1e-9):
    """The exact optimum of eq:QP in two variables, ``min |u - u_n|^2`` s.t. ``A u <= b`` (rows
    normalised, ``|a| = 1`` or 0) and the box, or None if that problem is empty.

    The optimum is the projection of ``u_n`` onto the face of its active set, and in R^2 at most
    two constraints (rows or box sides) are needed to define it, so it is the cheapest of the
    candidates ``u_n``, its projection on each line, and the intersection of each pair of lines
    that meets every constraint to ``tol`` (m/s^2). Used by policy 'minimax' when OSQP's answer
    fails the check of a problem that is not empty."""
    U = float(accel_limit)
    A = np.asarray(A, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1)
    norm = np.hypot(A[:, 0], A[:, 1])
    flat = norm < ROW_NORM_MIN
    if np.any(flat & (b < -tol)):
        return None  # a row no input can meet
    G = np.vstack([A[~flat], np.eye(2), -np.eye(2)])
    h = np.concatenate([b[~flat], np.full(4, U)])
    un = np.asarray(u_nominal, dtype=float)
    i, j = np.triu_indices(len(h), 1)
    det = G[i, 0] * G[j, 1] - G[i, 1] * G[j, 0]
    ok = np.abs(det) > 1e-12
    i, j, det = i[ok], j[ok], det[ok]
    corners = np.stack(
        [(h[i] * G[j, 1] - h[j] * G[i, 1]) / det, (G[i, 0] * h[j] - G[j, 0] * h[i]) / det], axis=1
    )
    candidates = np.vstack([un[None], un[None] - (G @ un - h)[:, None] * G, corners])
    feasible = np.all(candidates @ G.T <= h + tol, axis=1)
    if not feasible.any():
        return None
    candidates = candidates[feasible]
    best = candidates[np.argmin(((candidates - un) ** 2).sum(axis=1))]
    return np.clip(best, -U, U)


def minimax_violation(A, b, accel_limit) -> float:
    """Stage 3 of policy 'minimax': the least achievable largest violation of the rows
    ``A u <= b`` (normalised) over the box, ``t* = min_{|u|_inf <= U} max_r (a_r^T u - b_r)``,
    at least 0: an LP in ``(u_x, u_y, t)`` (scipy's HiGHS). Rows with ``a = 0`` cannot be moved
    by the input and are left out (their violation is whatever it is)."""
    from scipy.optimize import linprog

    A = np.asarray(A, dtype=float).reshape(-1, 2)
    b = np.asarray(b, dtype=float).reshape(-1)
    live = np.hypot(A[:, 0], A[:, 1]) >= ROW_NORM_MIN
    if not live.any():
        return 0.0
    A, b = A[live], b[live]
    U = float(accel_limit)
    res = linprog(
        [0.0, 0.0, 1.0],
        A_ub=np.hstack([A, -np.ones((len(b), 1))]),
        b_ub=b,
        bounds=[(-U, U), (-U, U), (None, None)],
        method='highs',
    )
    if res.status != 0:  # never seen; the largest violation of the box's worst point bounds t*
        return float(np.max(U * np.abs(A).sum(axis=1) - b))
    return max(float(res.fun), 0.0)
