"""The env's trajectory against an independent ODE solution (scipy.integrate.solve_ivp)."""

import numpy as np
import pytest
import scipy.integrate

import bcast_env
from bcast_env import Plant, PlantGenerated


def _solve_piecewise(plant, x0, inputs, dt):
    """Integrate eq. (1) with input inputs[k] held over [k dt, (k+1) dt); return x at the grid."""
    xs = [np.array(x0, float)]
    for u in inputs:
        sol = scipy.integrate.solve_ivp(
            lambda t, x, u=u: plant.A @ x + plant.b * u,
            (0.0, dt),
            xs[-1],
            method="DOP853",
            rtol=1e-12,
            atol=1e-12,
        )
        xs.append(sol.y[:, -1])
    return np.array(xs)


# 1/(s+1) + 1/(s+2) + 1/(s+3) is SPR (a sum of SPR terms); (s+2)/(s+1) = 1 + 1/(s+1) is SPR
# with a direct term d = 1
@pytest.mark.parametrize(
    "plant",
    [
        Plant.paper(),
        Plant.from_tf([3.0, 12.0, 11.0], [1.0, 6.0, 11.0, 6.0]),
        Plant.from_tf([1.0, 2.0], [1.0, 1.0]),
    ],
    ids=["paper", "third-order", "biproper"],
)
def test_env_output_matches_solve_ivp_for_a_known_input_sequence(plant):
    rng = np.random.default_rng(42)
    dt, n_steps, m = 2e-3, 150, 3
    u_cmd = rng.uniform(0.0, 3.0, size=(n_steps, m))
    ref = float(plant.dc_gain) * 4.0  # u_r = 4 is inside [0, 9]
    env = bcast_env.parallel_env(
        plant=plant, n_agents=m, dt=dt, t_final=n_steps * dt, reference=ref, faults=[(1, 0.1, "scale", 0.5)]
    )
    obs, _ = env.reset()
    # at rest with no input applied yet y_p(0) = 0, so e(0) = y_r = G(0) u_r (float32 rounding)
    assert float(obs["agent_0"][0]) == pytest.approx(ref, rel=1e-6)
    y_env, y_ref = [], []
    for k in range(n_steps):
        obs, _, _, _, infos = env.step({f"agent_{i}": u_cmd[k, i : i + 1] for i in range(m)})
        y_env.append(infos["agent_0"]["y"])
        y_ref.append(infos["agent_0"]["y_ref"])
    # the reference holds the equilibrium of u_r = 4: y_r = c x_r + d u_r = G(0) u_r, eq. (5)
    np.testing.assert_allclose(y_ref, ref, rtol=1e-12)
    applied = u_cmd.copy()
    applied[int(round(0.1 / dt)) :, 1] *= 0.5  # the fault, from t = 0.1 s on
    xs = _solve_piecewise(plant, np.zeros(plant.n_states), applied.sum(axis=1), dt)
    y_ode = xs[1:] @ plant.c + plant.d * applied.sum(axis=1)
    scale = np.abs(y_ode).max()
    # exact ZOH vs an adaptive 8th-order solver at rtol 1e-12: agreement to ~1e-9 relative
    np.testing.assert_allclose(y_env, y_ode, rtol=0, atol=1e-8 * scale)


def test_plant_generated_reference_matches_solve_ivp():
    plant = Plant.paper()
    dt, t_final = 1e-3, 0.3
    ref = PlantGenerated([(0.0, 20.0), (0.1, 5.0), (0.2, 12.0)])
    env = bcast_env.parallel_env(dt=dt, t_final=t_final, reference=ref)
    env.reset()
    y_r = []
    for _ in range(300):
        _, _, _, _, infos = env.step({a: np.array([1.0]) for a in env.possible_agents})
        y_r.append(infos["agent_0"]["y_ref"])
    u_r = np.repeat([20.0, 5.0, 12.0], 100)  # DC gain 1: u_r = y_r levels
    xs = _solve_piecewise(plant, plant.equilibrium(20.0), u_r, dt)
    np.testing.assert_allclose(y_r, xs[1:] @ plant.c, rtol=0, atol=1e-8 * 20.0)
    # the generated reference is continuous: it does not jump at the switch (unlike Levels)
    assert abs(y_r[100] - y_r[99]) < 0.1 * abs(20.0 - 5.0)


def test_levels_reference_jumps_to_new_equilibrium():
    env = bcast_env.parallel_env(dt=1e-3, t_final=0.3)  # Condition 1 reference
    env.reset()
    y_r = []
    for _ in range(300):
        _, _, _, _, infos = env.step({a: np.array([1.0]) for a in env.possible_agents})
        y_r.append(infos["agent_0"]["y_ref"])
    np.testing.assert_allclose(y_r[:199], 28.0, rtol=1e-12)
    np.testing.assert_allclose(y_r[199:], 10.0, rtol=1e-12)  # t = 0.2 s at index 199
    np.testing.assert_allclose(env.state()[2:], [0.0, 10.0 / 4900.0], atol=1e-15)


def test_output_integral_matches_quadrature_over_steps():
    plant = Plant.paper()
    disc = plant.discretize(1e-3)
    from bcast_env.dynamics import output_integral

    x0 = np.array([0.01, 0.002])
    sol = scipy.integrate.solve_ivp(
        lambda t, x: plant.A @ x + plant.b * 7.0, (0, 1e-3), x0, dense_output=True, rtol=1e-12, atol=1e-14
    )
    ts = np.linspace(0, 1e-3, 2001)
    ys = plant.c @ sol.sol(ts)
    quad = scipy.integrate.simpson(ys, x=ts)
    assert float(output_integral(disc, x0, 7.0)) == pytest.approx(quad, rel=1e-9)
