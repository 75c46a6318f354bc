"""Invariants of the plant core: equilibrium, continuity, linearisation, energy, golden file."""

from pathlib import Path

import numpy as np
import pytest

from r2r_toolkit.plant import (
    Plant,
    PlantConfigError,
    PlantParams,
    discretize,
    equilibrium,
    feedforward_torque,
    linearize,
    steady_state_velocity,
)

GOLDEN = Path(__file__).parent / "data" / "golden_three_section.npz"


def lines():
    yield PlantParams()
    for n in range(1, 9):
        yield PlantParams(n_sections=n)
    yield PlantParams(n_sections=4, L=[0.8, 1.0, 1.5, 1.2], J=[0.9, 1.0, 1.1, 1.4], R=[0.04, 0.04, 0.05, 0.05],
                      f_b=[10, 9, 11, 10])
    yield PlantParams(n_sections=3, T_in=5.0, T_out=12.0)


@pytest.mark.parametrize("params", list(lines()))
@pytest.mark.parametrize("integrator", ["euler", "rk4"])
def test_equilibrium_is_a_fixed_point(params, integrator):
    params = params.with_updates(integrator=integrator)
    n = params.n_sections
    rng = np.random.default_rng(n)
    T_ref = rng.uniform(20, 40, size=(5, n))
    v0 = rng.uniform(0.008, 0.012, size=5)
    T, v, u = equilibrium(params, T_ref, v0)
    T1, v1 = Plant(params).step(T, v, v0, u)
    np.testing.assert_allclose(T1, T, atol=1e-9)
    np.testing.assert_allclose(v1, v, atol=1e-12)


def test_paper_steady_state_numbers():
    p = PlantParams()
    T, v, u = equilibrium(p, np.full(3, 30.0), 0.01)
    np.testing.assert_allclose(v, 0.01 * 2400 / 2370)  # ~0.0101 m/s, the paper's figure
    np.testing.assert_allclose(u[:2], 10 * v[:2] / 0.04)  # friction only: 2.53 N m
    np.testing.assert_allclose(u[2], 10 * v[2] / 0.04 + 0.04 * 30)  # + R T_N: 3.73 N m
    assert np.all(np.abs(u) > 2.0)  # beyond u_scale = 2 N m: the literal reading cannot hold it


@pytest.mark.parametrize("params", list(lines()))
def test_mass_continuity_at_steady_state(params):
    """Strained-web mass flow v_i (1 - T_i/EA) is the same through every roller."""
    n = params.n_sections
    T_ref = np.linspace(22, 38, n)
    v = steady_state_velocity(params, T_ref, 0.01)
    flow = v * (1 - T_ref / params.EA)
    np.testing.assert_allclose(flow, 0.01 * (1 - params.T_in / params.EA), rtol=1e-12)


def test_mass_balance_of_each_span_transient():
    """Eq. 1 is d/dt(L (1 - eps)) style continuity: with T_in = 0, the strained length of span i
    changes by inflow minus outflow; check dT_i/dt against its flux form."""
    p = PlantParams(n_sections=4, L=[0.5, 1.0, 2.0, 1.5])
    rng = np.random.default_rng(0)
    T = rng.uniform(10, 50, size=(3, 4))
    v = rng.uniform(0.005, 0.02, size=(3, 4))
    v0 = rng.uniform(0.005, 0.02, size=3)
    dT, _ = Plant(p).derivatives(T, v, v0, np.zeros((3, 4)))
    EA, L = p.EA, np.array([0.5, 1.0, 2.0, 1.5])
    T_prev = np.concatenate([np.zeros((3, 1)), T[:, :-1]], axis=1)
    v_prev = np.concatenate([v0[:, None], v[:, :-1]], axis=1)
    flux = (v * (EA - T) - v_prev * (EA - T_prev)) / L  # outflow minus inflow of unstrained web
    np.testing.assert_allclose(dT, flux, rtol=1e-12)


@pytest.mark.parametrize("params", list(lines()))
def test_linearisation_matches_finite_differences(params):
    n = params.n_sections
    rng = np.random.default_rng(1)
    T = rng.uniform(20, 40, n)
    v = rng.uniform(0.008, 0.012, n)
    v0, u = 0.0101, rng.uniform(1, 4, n)
    model = linearize(params, T, v, v0, u)
    plant = Plant(params)

    def f(x, uu, vv0):
        dT, dv = plant.derivatives(x[None, :n], x[None, n:], np.array([vv0]), uu[None])
        return np.concatenate([dT[0], dv[0]])

    x = np.concatenate([T, v])
    h = 1e-6
    A_fd = np.column_stack([(f(x + h * e, u, v0) - f(x - h * e, u, v0)) / (2 * h) for e in np.eye(2 * n)])
    B_fd = np.column_stack([(f(x, u + h * e, v0) - f(x, u - h * e, v0)) / (2 * h) for e in np.eye(n)])
    E_fd = ((f(x, u, v0 + h) - f(x, u, v0 - h)) / (2 * h))[:, None]
    np.testing.assert_allclose(model.A, A_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(model.B, B_fd, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(model.E, E_fd, rtol=1e-6, atol=1e-6)
    disc = discretize(model, params.dt, "euler")
    np.testing.assert_allclose(disc.A, np.eye(2 * n) + params.dt * model.A)


def test_euler_discrete_pair_predicts_one_step():
    p = PlantParams()
    T, v, u = equilibrium(p, np.full(3, 30.0), 0.01)
    d = discretize(linearize(p, T, v, 0.01, u), p.dt)
    dx = np.array([0.3, -0.2, 0.1, 1e-4, -2e-4, 5e-5])
    du = np.array([0.05, -0.02, 0.03])
    T1, v1 = Plant(p).step(T[None] + dx[:3], v[None] + dx[3:], np.array([0.01]), u[None] + du)
    pred = d.A @ dx + d.B @ du
    # the only nonlinearity is the bilinear transport term: its error is dt * |dv| |dT| / L
    np.testing.assert_allclose(np.concatenate([T1[0] - T, v1[0] - v]), pred, atol=1e-6)


def test_open_loop_energy_decays():
    """With feed-forward torque held, a perturbation's quadratic energy (Lyapunov function of the
    stable linearisation) falls monotonically on the nonlinear plant: friction dissipates it."""
    from scipy.linalg import solve_continuous_lyapunov

    p = PlantParams()
    T, v, u = equilibrium(p, np.full(3, 30.0), 0.01)
    m = linearize(p, T, v, 0.01, u)
    assert np.all(np.linalg.eigvals(m.A).real < 0)
    P = solve_continuous_lyapunov(m.A.T, -np.eye(6))
    x = np.concatenate([T + [1.0, -0.5, 0.3], v + [2e-4, 0, -1e-4]])[None]
    plant = Plant(p.with_updates(integrator="rk4"))
    energy = []
    for _ in range(300):
        dx = x[0] - np.concatenate([T, v])
        energy.append(dx @ P @ dx)
        Tn, vn = plant.step(x[:, :3], x[:, 3:], np.array([0.01]), u[None])
        x = np.concatenate([Tn, vn], axis=1)
    assert np.all(np.diff(energy) < 0)
    assert energy[-1] < 0.6 * energy[0]


def test_rk4_and_euler_agree_for_small_steps():
    p = PlantParams(dt=0.01)
    T, v, u = equilibrium(p, np.full(3, 30.0), 0.01)
    u = u + np.array([0.1, -0.1, 0.05])
    a = Plant(p.with_updates(integrator="euler", substeps=50))
    b = Plant(p.with_updates(integrator="rk4"))
    Ta, va, Tb, vb = T[None], v[None], T[None], v[None]
    for _ in range(100):
        Ta, va = a.step(Ta, va, np.array([0.01]), u[None])
        Tb, vb = b.step(Tb, vb, np.array([0.01]), u[None])
    np.testing.assert_allclose(Ta, Tb, atol=2e-3)


def test_batch_matches_single():
    p = PlantParams(n_sections=5)
    rng = np.random.default_rng(3)
    T = rng.uniform(20, 40, (7, 5))
    v = rng.uniform(0.008, 0.012, (7, 5))
    v0 = rng.uniform(0.008, 0.012, 7)
    u = rng.uniform(1, 4, (7, 5))
    Tb, vb = Plant(p).step(T, v, v0, u)
    for b in range(7):
        Ts, vs = Plant(p).step(T[b:b + 1], v[b:b + 1], v0[b:b + 1], u[b:b + 1])
        np.testing.assert_array_equal(Ts[0], Tb[b])
        np.testing.assert_array_equal(vs[0], vb[b])


def golden_trajectory():
    p = PlantParams()
    T, v, u = equilibrium(p, np.array([30.0, 20.0, 30.0]), 0.01)
    k = np.arange(400)
    torque = u[None] + 0.3 * np.stack([np.sin(0.05 * k), np.cos(0.03 * k), np.sign(np.sin(0.02 * k))], axis=1)
    plant = Plant(p)
    Ts, vs = [T], [v]
    Tc, vc = T[None], v[None]
    for kk in k:
        Tc, vc = plant.step(Tc, vc, np.array([0.01]), torque[kk][None])
        Ts.append(Tc[0])
        vs.append(vc[0])
    return torque, np.array(Ts), np.array(vs)


def test_golden_trajectory():
    torque, T, v = golden_trajectory()
    ref = np.load(GOLDEN)
    np.testing.assert_allclose(torque, ref["torque"])
    np.testing.assert_allclose(T, ref["T"], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(v, ref["v"], rtol=1e-10, atol=1e-13)


@pytest.mark.parametrize(
    "kwargs, field",
    [({"n_sections": 0}, "n_sections"), ({"L": -1.0}, "L"), ({"J": 0.0}, "J"), ({"dt": 0.0}, "dt"),
     ({"n_sections": 3, "L": [1.0, 2.0]}, "L"), ({"T_out": 3000.0}, "T_out"), ({"integrator": "rk45"}, "integrator"),
     ({"E": -1.0}, "E")],
)
def test_bad_parameters_name_the_field(kwargs, field):
    with pytest.raises(PlantConfigError, match=f"^{field}="):
        PlantParams(**kwargs)


def test_feedforward_with_outlet_tension():
    p = PlantParams(T_out=30.0)
    T, v, u = equilibrium(p, np.full(3, 30.0), 0.01)
    np.testing.assert_allclose(u, 10 * v / 0.04)
    np.testing.assert_allclose(feedforward_torque(p, T, v), u)
