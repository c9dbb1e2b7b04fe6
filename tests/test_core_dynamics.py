"""ZOH integrator (rlgl_world.core.dynamics) against a tight numerical integration, and the
world's compiled step against the numpy expressions."""

import numpy as np
from hypothesis import example, given
from hypothesis import strategies as st
from references import examples
from scipy.integrate import solve_ivp

from rlgl_world.core.dynamics import step_live, zoh_coefficients, zoh_step

KL, KU = 0.0141, 0.2368


def ivp(p, v, u, kappa, dt):
    def f(_t, y):
        return np.concatenate([y[2:], u - kappa * y[2:]])

    sol = solve_ivp(f, (0.0, dt), np.concatenate([p, v]), method='DOP853', rtol=1e-12, atol=1e-14)
    return sol.y[:2, -1], sol.y[2:, -1]


@examples(60)
@example(
    p=(0.0, 0.0), v=(0.0, 0.0), u=(0.0, 0.5), kappa=2.2250738585e-313, dt=0.001
)  # subnormal kappa dt
@given(
    p=st.tuples(st.floats(0, 5), st.floats(0, 35)),
    v=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
    u=st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)),
    kappa=st.one_of(st.floats(KL, KU), st.floats(0.0, 1e-6), st.just(0.0), st.floats(1.0, 50.0)),
    dt=st.sampled_from([1e-3, 0.01, 0.1, 1.0, 5.0]),
)
def test_zoh_matches_solve_ivp(p, v, u, kappa, dt):
    p, v, u = np.array(p), np.array(v), np.array(u)
    pe, ve = ivp(p, v, u, kappa, dt)
    pz, vz = zoh_step(p[None], v[None], u[None], np.array([kappa]), dt)
    np.testing.assert_allclose(vz[0], ve, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(pz[0], pe, rtol=1e-10, atol=1e-12)
    # the displacement itself (small against p) must be right too
    np.testing.assert_allclose(pz[0] - p, pe - p, rtol=1e-9, atol=1e-13)


def test_zoh_vectorised_and_not_euler():
    rng = np.random.default_rng(3)
    N = 7
    p = rng.uniform(0, 5, (N, 2))
    v = rng.uniform(-2, 2, (N, 2))
    u = rng.uniform(-0.5, 0.5, (N, 2))
    k = rng.uniform(KL, KU, N)
    pz, vz = zoh_step(p, v, u, k, 0.5)
    for i in range(N):
        pe, ve = ivp(p[i], v[i], u[i], k[i], 0.5)
        np.testing.assert_allclose(pz[i], pe, rtol=1e-10)
        np.testing.assert_allclose(vz[i], ve, rtol=1e-10)
    # a big step is not Euler: Euler's velocity error here is O(kappa dt^2)
    ve_euler = v + 0.5 * (u - k[:, None] * v)
    assert np.abs(ve_euler - vz).max() > 1e-4


def test_zoh_small_kappa_dt_continuity():
    # both sides of the series switch (kappa dt = 1e-2) agree with the ivp to 1e-12 relative
    p, v, u = np.zeros((1, 2)), np.array([[1.0, -0.7]]), np.array([[0.3, 0.2]])
    for kappa in (0.9999e-2, 1.0001e-2, 1e-8):
        pz, vz = zoh_step(p, v, u, np.array([kappa]), 1.0)
        pe, ve = ivp(p[0], v[0], u[0], kappa, 1.0)
        np.testing.assert_allclose(pz[0], pe, rtol=1e-12)
        np.testing.assert_allclose(vz[0], ve, rtol=1e-12)


finite = st.floats(-1e3, 1e3, allow_subnormal=True)


@examples(100)
@given(
    n=st.integers(1, 6),
    data=st.data(),
    dt=st.sampled_from([1e-3, 0.01, 0.1]),
)
def test_step_live_is_the_numpy_step_bit_for_bit(n, data, dt):
    """step_live: inputs clipped to each robot's box (NaN stays NaN, as np.clip), zoh_step for
    the live robots, the others kept in place at rest; the same bits as numpy gives."""

    def arrays(shape, elements):
        return np.array(data.draw(st.lists(elements, min_size=n * shape, max_size=n * shape)))

    p = arrays(2, finite).reshape(n, 2)
    v = arrays(2, st.floats(-5, 5)).reshape(n, 2)
    u = arrays(2, st.one_of(finite, st.just(np.nan), st.just(-0.0))).reshape(n, 2)
    accel = arrays(1, st.floats(0.01, 2.0))
    kappa = arrays(1, st.one_of(st.floats(KL, KU), st.just(0.0)))
    live = arrays(1, st.booleans()).astype(bool)
    coefficients = zoh_coefficients(kappa, dt)
    p_new, v_new = step_live(p, v, u, accel, live, *coefficients)
    clipped = np.clip(u, -accel[:, None], accel[:, None])
    p_ref, v_ref = zoh_step(p, v, clipped, kappa, dt, coefficients)
    p_ref = np.where(live[:, None], p_ref, p)
    v_ref = np.where(live[:, None], v_ref, 0.0)
    assert p_new.tobytes() == p_ref.tobytes() and v_new.tobytes() == v_ref.tobytes()
