"""Kepler propagation against an independent reference: scipy's DOP853 on the two-body ODE."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from msfi_core.astro import kepler
from msfi_core.astro.constants import MU_EARTH


def integrate(r0, v0, dt):
    def rhs(_, y):
        r = y[:3]
        return np.concatenate([y[3:], -MU_EARTH * r / np.linalg.norm(r) ** 3])
    sol = solve_ivp(rhs, (0.0, dt), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12, atol=1e-12)
    return sol.y[:3, -1], sol.y[3:, -1]


def random_states(rng, n, hyperbolic=False):
    out = []
    for _ in range(n):
        if hyperbolic:
            rp = rng.uniform(6600, 9000)
            e = rng.uniform(1.05, 3.0)
            a = rp / (1 - e)          # negative
        else:
            a = rng.uniform(6700, 42000)
            e = rng.uniform(0, min(0.7, 1 - 6600 / a))
        nu_max = np.arccos(-1 / e) * 0.8 if hyperbolic else np.pi
        nu = rng.uniform(-nu_max, nu_max)
        out.append(kepler.elements_to_state(a, e, rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi),
                                            rng.uniform(0, 2 * np.pi), nu))
    return out


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
def test_elliptic_24h_within_1m(sign):
    rng = np.random.default_rng(11)
    for r0, v0 in random_states(rng, 6):
        dt = sign * 86400.0
        r_ref, v_ref = integrate(r0, v0, dt)
        r, v = kepler.propagate(r0, v0, dt)
        assert np.linalg.norm(r - r_ref) < 1e-3, "position off by more than 1 m"
        assert np.linalg.norm(v - v_ref) < 1e-6


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
def test_hyperbolic_within_1m(sign):
    rng = np.random.default_rng(12)
    for r0, v0 in random_states(rng, 6, hyperbolic=True):
        dt = sign * 6 * 3600.0
        r_ref, v_ref = integrate(r0, v0, dt)
        r, v = kepler.propagate(r0, v0, dt)
        # a hyperbola from near-perigee goes tens of thousands of km: 1 m absolute still holds
        if np.linalg.norm(r_ref) < 6378.0:
            continue        # backward into the Earth's centre region: not a physical case
        assert np.linalg.norm(r - r_ref) < 1e-3
        assert np.linalg.norm(v - v_ref) < 1e-6


@pytest.mark.parametrize("sign", [1.0, -1.0], ids=["forward", "backward"])
def test_fast_hyperbolas_over_long_spans(sign):
    # escape at tens of km/s for up to a day (the optimiser meets such legs among its random
    # individuals): a start chi = sqrt(mu) t / r0 overflowed sinh there and the iteration stalled
    rng = np.random.default_rng(13)
    for k in range(8):
        rp = rng.uniform(6600, 9000)
        e = rng.uniform(3.0, 15.0)
        r0, v0 = kepler.elements_to_state(rp / (1 - e), e, rng.uniform(0, np.pi), rng.uniform(0, 2 * np.pi),
                                          rng.uniform(0, 2 * np.pi), 0.0)
        dt = sign * rng.uniform(3 * 3600.0, 86400.0)
        r_ref, v_ref = integrate(r0, v0, dt)
        r, v = kepler.propagate(r0, v0, dt)
        assert np.linalg.norm(r - r_ref) < 1e-3 * max(1.0, np.linalg.norm(r_ref) / 1e5)
        assert np.linalg.norm(v - v_ref) < 1e-6


def test_batched_equals_one_by_one_and_broadcasts():
    rng = np.random.default_rng(3)
    states = random_states(rng, 20)
    r0 = np.array([s[0] for s in states])
    v0 = np.array([s[1] for s in states])
    dt = rng.uniform(-5e4, 5e4, 20)
    r, v = kepler.propagate(r0, v0, dt)
    for k in range(20):
        rk, vk = kepler.propagate(r0[k], v0[k], dt[k])
        assert np.allclose(rk, r[k], atol=1e-9) and np.allclose(vk, v[k], atol=1e-12)
    # one state, many times
    times = np.linspace(0, 86400, 7)
    rr, vv = kepler.propagate(r0[0], v0[0], times)
    assert rr.shape == (7, 3) and vv.shape == (7, 3)
    assert np.allclose(rr[0], r0[0], atol=1e-9)


def test_energy_and_momentum_conserved_over_long_span():
    r0, v0 = kepler.elements_to_state(7000.0, 0.01, 1.7, 0.2, 0.3, 0.4)
    r, v = kepler.propagate(r0, v0, 30 * 86400.0 + 123.4)
    energy = lambda r, v: np.dot(v, v) / 2 - MU_EARTH / np.linalg.norm(r)
    assert abs(energy(r, v) - energy(r0, v0)) < 1e-10
    assert np.allclose(np.cross(r, v), np.cross(r0, v0), rtol=1e-11)


def test_non_finite_input_gives_nan_not_exception():
    r, v = kepler.propagate(np.array([[np.nan, 0, 0], [7000.0, 0, 0]]),
                            np.array([[0, 7.5, 0], [0, 7.5, 0]]), np.array([10.0, np.inf]))
    assert np.isnan(r[0]).all()
    assert not np.isfinite(r[1]).all()


def test_elements_round_trip():
    rng = np.random.default_rng(5)
    for _ in range(50):
        a, e = rng.uniform(6700, 30000), rng.uniform(0.001, 0.6)
        i, raan, argp, nu = rng.uniform(0.01, 3.1), *rng.uniform(0, 2 * np.pi, 3)
        el = kepler.state_to_elements(*kepler.elements_to_state(a, e, i, raan, argp, nu))
        assert np.isclose(el["a"], a, rtol=1e-10) and np.isclose(el["e"], e, atol=1e-10)
        for got, want in ((el["i"], i), (el["raan"], raan), (el["argp"], argp), (el["nu"], nu)):
            assert abs(np.angle(np.exp(1j * (got - want)))) < 1e-8


def test_stumpff_continuous_across_series_switch():
    z = np.array([0.1 - 1e-12, 0.1 + 1e-12, -0.1 + 1e-12, -0.1 - 1e-12, 0.0])
    c, s = kepler.stumpff(z)
    assert abs(c[0] - c[1]) < 1e-12 and abs(s[0] - s[1]) < 1e-12
    assert abs(c[2] - c[3]) < 1e-12 and abs(s[2] - s[3]) < 1e-12
    assert c[4] == 0.5 and np.isclose(s[4], 1 / 6)


def test_perigee_radius():
    r, v = kepler.elements_to_state(8000.0, 0.1, 0.5, 0.1, 0.2, 2.0)
    assert np.isclose(kepler.perigee_radius(r, v), 8000.0 * 0.9, rtol=1e-12)


@pytest.mark.parametrize("e", [0.0, 0.3, 0.8, 2.5], ids=["circular", "e0.3", "e0.8", "hyperbolic"])
def test_warm_started_sweep_equals_cold_calls(e):
    # the TPC sweep propagates one state to evenly spaced times, each call started from the
    # previous calls' solutions; across a period boundary (the span is reduced modulo the
    # period, so the start is then far off) the fallback must still give the same states
    a = 7200.0 / (1 - e) if e < 1 else 7200.0 / (1 - e)
    r0, v0 = kepler.elements_to_state(a, e, 0.7, 0.1, 0.4, 0.3)
    span = kepler.period(a) * 1.3 if e < 1 else 4 * 3600.0
    chi = np.full(2, np.nan)
    r_c, v_c, r_w, v_w = (np.empty(3) for _ in range(4))
    iters_cold = iters_warm = 0
    for t in np.linspace(-0.1 * span, span, 120):
        iters_cold += kepler.kepler_one(r0, v0, t, MU_EARTH, r_c, v_c)
        iters_warm += kepler.kepler_one(r0, v0, t, MU_EARTH, r_w, v_w, 1e-13, 60, chi)
        assert np.linalg.norm(r_w - r_c) < 1e-8 and np.linalg.norm(v_w - v_c) < 1e-11
    assert np.isfinite(chi).all()
    # the point: fewer iterations on eccentric and hyperbolic orbits (circular ones start exact)
    assert iters_warm < (0.9 * iters_cold if e > 0 else iters_cold + 5)
