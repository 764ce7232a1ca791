"""Plant: validation, constructors, DC gain, equilibrium, exact discretisation."""

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import bcast_env
from bcast_env import Plant, check_spr
from bcast_env.dynamics import output, output_integral, zoh_step
from bcast_env.validation import ParameterTypeError


def test_paper_plant_is_eq_12():
    p = Plant.paper()
    # G(s) = (75 s + 4900) / (s^2 + 98 s + 4900), eq. (12)
    s = np.array([0.0, 1j, 10j, 100j, 2.0 + 3j])
    expected = (75 * s + 4900) / (s**2 + 98 * s + 4900)
    np.testing.assert_allclose(p.transfer(s), expected, rtol=1e-12)
    assert p.dc_gain == pytest.approx(1.0, rel=1e-12)


def test_from_tf_matches_transfer_function():
    p = Plant.from_tf([2.0, 3.0, 1.0], [1.0, 4.0, 5.0, 2.0])
    s = np.array([0.0, 0.5j, 3j, 1.0 + 1j])
    expected = (2 * s**2 + 3 * s + 1) / (s**3 + 4 * s**2 + 5 * s + 2)
    np.testing.assert_allclose(p.transfer(s), expected, rtol=1e-10)
    biproper = Plant.from_tf([1.0, 2.0], [1.0, 1.0])
    assert biproper.d == pytest.approx(1.0)
    assert biproper.dc_gain == pytest.approx(2.0)


def test_equilibrium_is_derived_not_printed():
    # The paper prints x_r(0) = -[0, 1]^T u_r (eq. 14) and y_r = -beta0 u_r (eq. 15); the
    # correct values for the realisation (13) are x = [0, u_r / alpha0] and y_r = G(0) u_r.
    p = Plant.paper()
    x = p.equilibrium(10.0)
    np.testing.assert_allclose(x, [0.0, 10.0 / 4900.0], atol=1e-15)
    np.testing.assert_allclose(p.A @ x + p.b * 10.0, 0.0, atol=1e-12)
    assert float(output(p, x, 10.0)) == pytest.approx(10.0, rel=1e-12)
    assert p.input_for_output(28.0) == pytest.approx(28.0, rel=1e-12)


def test_output_adds_the_direct_feedthrough():
    # G(s) = (s + 2) / (s + 1) = 1 + 1 / (s + 1): d = 1 and G(0) = 2 (read off the coefficients)
    p = Plant.from_tf([1.0, 2.0], [1.0, 1.0])
    assert p.d == pytest.approx(1.0, rel=1e-12)
    # at the equilibrium of u = 3 the output is G(0) u = 6, eq. (1) with dx/dt = 0
    assert float(output(p, p.equilibrium(3.0), 3.0)) == pytest.approx(6.0, rel=1e-12)
    # from rest only the direct term acts: y = d u = 3
    assert float(output(p, np.zeros(1), 3.0)) == pytest.approx(3.0, rel=1e-12)


def test_input_for_output_divides_by_the_dc_gain_for_numbers_and_arrays():
    # G(s) = (s + 2) / (s + 1): G(0) = 2, so y = 4 and 6 need u = 2 and 3 (eq. 14's equilibrium)
    p = Plant.from_tf([1.0, 2.0], [1.0, 1.0])
    assert p.input_for_output(4.0) == pytest.approx(2.0, rel=1e-12)
    np.testing.assert_allclose(p.input_for_output(np.array([4.0, 6.0])), [2.0, 3.0], rtol=1e-12)
    np.testing.assert_allclose(p.input_for_output([[4.0], [-6.0]]), [[2.0], [-3.0]], rtol=1e-12)


def test_output_integral_counts_the_direct_term():
    # G(s) = 1 + 1 / (s + 1): dx/dt = -x + u, y = x + u, so from x0 with u held
    # y(t) = 2 u + (x0 - u) e^-t and int_0^dt y = 2 u dt + (x0 - u) (1 - e^-dt)
    p = Plant.from_tf([1.0, 2.0], [1.0, 1.0])
    dt, x0, u = 0.1, 0.5, 2.0
    want = 2.0 * u * dt + (x0 - u) * (1.0 - np.exp(-dt))
    assert float(output_integral(p.discretize(dt), np.array([x0]), u)) == pytest.approx(want, rel=1e-12)
    assert float(zoh_step(p.discretize(dt), np.array([x0]), u)[0]) == pytest.approx(
        u + (x0 - u) * np.exp(-dt), rel=1e-12
    )


def test_zoh_matches_matrix_exponential_and_is_cached():
    p = Plant.paper()
    dt = 1e-3
    d = p.discretize(dt)
    assert p.discretize(dt) is d
    np.testing.assert_allclose(d.Ad, scipy.linalg.expm(p.A * dt), rtol=1e-12, atol=1e-14)
    # Bd = int_0^dt expm(A s) ds b = A^-1 (Ad - I) b
    np.testing.assert_allclose(d.Bd, np.linalg.solve(p.A, (d.Ad - np.eye(2)) @ p.b), rtol=1e-9)


def test_zoh_step_and_output_integral_match_ode_solution():
    p = Plant.from_tf([1.0, 3.0, 2.0], [1.0, 2.0, 3.0, 1.0])
    dt = 0.05
    d = p.discretize(dt)
    x0 = np.array([0.3, -0.2, 0.1])
    u = 1.7

    def rhs(t, z):
        x = z[:3]
        return np.concatenate([p.A @ x + p.b * u, [p.c @ x + p.d * u]])

    sol = scipy.integrate.solve_ivp(rhs, (0, dt), np.concatenate([x0, [0.0]]), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(zoh_step(d, x0, u), sol.y[:3, -1], rtol=1e-9, atol=1e-12)
    assert float(output_integral(d, x0, u)) == pytest.approx(sol.y[3, -1], rel=1e-9, abs=1e-12)


def test_zoh_step_is_batched():
    p = Plant.paper()
    d = p.discretize(1e-4)
    rng = np.random.default_rng(0)
    x = rng.normal(size=(5, 4, 2))
    u = rng.normal(size=(5, 4))
    out = zoh_step(d, x, u)
    assert out.shape == (5, 4, 2)
    np.testing.assert_allclose(out[3, 2], d.Ad @ x[3, 2] + d.Bd * u[3, 2], rtol=1e-13)


def test_plant_is_frozen_and_picklable():
    import pickle

    p = Plant.paper()
    with pytest.raises(AttributeError):
        p.d = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        p.A[0, 0] = 1.0
    q = pickle.loads(pickle.dumps(p))
    assert q == p
    np.testing.assert_array_equal(q.discretize(1e-4).Ad, p.discretize(1e-4).Ad)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(A=[[np.nan]], b=[1], c=[1]), "A must be finite"),
        (dict(A=[[-1.0]], b=[np.inf], c=[1]), "b must be finite"),
        (dict(A=[[-1.0, 0.0]], b=[1], c=[1]), "A must be square"),
        (dict(A=np.eye(2) * -1, b=[1, 0, 0], c=[1, 0]), r"b must have shape \(2,\)"),
        (dict(A=np.eye(2) * -1, b=[1, 0], c=[[1, 0], [0, 1]]), "c must be 1-dimensional"),
        (dict(A=[[-1.0]], b=[1], c=[1], d=[1.0, 2.0]), "d must be a scalar"),
        (dict(A=[["x"]], b=[1], c=[1]), "A must hold real numbers"),
    ],
)
def test_plant_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Plant(**kwargs)


def test_from_tf_rejects_improper_and_static():
    with pytest.raises(ValueError, match="improper"):
        Plant.from_tf([1.0, 0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match="degree >= 1"):
        Plant.from_tf([1.0], [2.0])


@pytest.mark.parametrize(
    "num, den, name, shape",
    [
        ([[1.0], [2.0]], [1.0, 1.0], "num", r"\(2, 1\)"),  # two outputs in scipy's tf2ss, was (s + 2)/(s + 1)
        ([[1.0, 2.0], [3.0, 4.0]], [1.0, 1.0], "num", r"\(2, 2\)"),
        ([1.0], [[1.0], [1.0]], "den", r"\(2, 1\)"),  # was 1/(s + 1)
    ],
)
def test_from_tf_refuses_several_rows_of_coefficients_instead_of_flattening_them(num, den, name, shape):
    with pytest.raises(ValueError, match=rf"{name} must be one polynomial .*got shape {shape}.*SISO"):
        Plant.from_tf(num, den)


def test_from_tf_takes_one_row_of_coefficients_as_the_polynomial():
    row, flat = Plant.from_tf([[1.0, 3.0]], [[1.0, 3.0, 2.0]]), Plant.from_tf([1.0, 3.0], [1.0, 3.0, 2.0])
    for s in (0.0, 1j, 10j):  # G(s) = (s + 3) / ((s + 1)(s + 2)): G(0) = 1.5
        assert abs(row.transfer(s) - flat.transfer(s)) <= 1e-15 * abs(flat.transfer(s))
    assert abs(row.transfer(0.0) - 1.5) <= 1e-12


@pytest.mark.parametrize("dt", [0.0, -1e-3, np.nan, np.inf])
def test_discretize_rejects_bad_dt(dt):
    with pytest.raises(ValueError, match="dt must be a finite positive"):
        Plant.paper().discretize(dt)


def test_singular_A_has_no_dc_gain():
    p = Plant([[0.0]], [1.0], [1.0])
    with pytest.raises(ValueError, match=r"singular or too ill-conditioned to invert \(cond\(A\) = inf"):
        _ = p.dc_gain
    # invertible, but time constants 1e15 apart: the message says why, not "singular" alone
    stiff = Plant(np.diag([-1e-3, -1e12]), [1e-3, 1e12], [1.0, 1.0], 0.0)
    with pytest.raises(ValueError, match=r"cond\(A\) = 1e\+15 > 1e14: .*time constants 1e14 apart"):
        _ = stiff.dc_gain


def test_discretize_refuses_an_exponential_that_is_not_finite():
    """scipy's expm returns NaN for entries of M dt beyond about 1e38 (measured: 1e42 * 1e-4
    gives Ad = 0, Bd = 1; 1e43 * 1e-4 NaN) and inf for an unstable plant over a long step:
    discretize raises, saying which, instead of returning NaN matrices."""
    big = Plant([[-1e50]], [1e50], [1.0])  # stable, SPR, DC gain 1: only badly scaled
    assert check_spr(big).verdict == "spr"
    with pytest.raises(
        ValueError, match=r"plant is not finite in float64: the largest entries of A dt \(1e\+46\)"
    ):
        big.discretize(1e-4)
    with pytest.raises(ValueError, match="rescale the model"):
        bcast_env.parallel_env(plant=big, reference=5.0)
    ok = Plant([[-1e42]], [1e42], [1.0]).discretize(1e-4)
    assert ok.Ad[0, 0] == 0.0 and ok.Bd[0] == pytest.approx(1.0, rel=1e-15)
    unstable = Plant([[1000.0]], [1.0], [1.0])
    msg = (
        r"not Hurwitz: largest Re\(eigenvalue\) 1e\+03 1/s grows by e\^1e\+03 in one step\); use a smaller dt"
    )
    with pytest.raises(ValueError, match=msg):
        unstable.discretize(1.0)
    assert np.isfinite(unstable.discretize(1e-3).Ad).all()
    # a stable plant with a huge b: badly scaled, not unstable (b dt = 1e56 works)
    assert np.isfinite(Plant([[-1.0]], [1e60], [1.0]).discretize(1e-4).Bd).all()


def test_discretize_names_the_entries_when_expm_is_not_finite(monkeypatch):
    """Where scipy's expm stops for a huge b depends on its release (b dt = 1e196 failed before
    scipy 1.17 and works on 1.17.1, whose limit is not monotonic in b), so the message is
    checked on an expm that returns inf: a stable plant is called badly scaled, not unstable."""
    import bcast_env.plant as plant_module

    monkeypatch.setattr(plant_module.scipy.linalg, "expm", lambda M: np.full(M.shape, np.inf))
    with pytest.raises(ValueError, match=r"A dt \(0\.0001\) and b dt \(1e\+196\).*rescale the model"):
        Plant([[-1.0]], [1e200], [1.0]).discretize(1e-4)


def test_from_tf_matches_tf2ss_and_keeps_small_coefficients():
    """``from_tf`` is scipy's controllable canonical form, without tf2ss's absolute 1e-14
    cut of leading numerator coefficients (which changed ``1e-15 / (s + 2)`` into a relative
    degree 2 plant and dropped a small ``d``)."""
    import scipy.signal

    rng = np.random.default_rng(3)
    for _ in range(50):
        n = int(rng.integers(1, 6))
        den = np.r_[rng.uniform(0.5, 2.0), rng.normal(size=n)]
        num = rng.normal(size=int(rng.integers(1, n + 2)))
        p = Plant.from_tf(num, den)
        A, B, C, D = scipy.signal.tf2ss(num, den)
        # the same operations as tf2ss: the same bits (scenario plants and their numbers unchanged)
        np.testing.assert_array_equal(p.A, A)
        np.testing.assert_array_equal(p.b, B[:, 0])
        np.testing.assert_array_equal(p.c, C[0])
        assert p.d == float(D[0, 0])
    s = np.array([0.0, 1j, 10j, 1e3j])
    small = [([1e-15, 1e-15], [1.0, 3.0, 2.0]), ([1.0, 5.0], [1e14, 1e14]), ([1e-15, 5e-15], [1.0, 1.0])]
    for num, den in small:
        p = Plant.from_tf(num, den)
        np.testing.assert_allclose(p.transfer(s), np.polyval(num, s) / np.polyval(den, s), rtol=1e-12)
    assert check_spr(Plant.from_tf([1e-15, 1e-15], [1.0, 3.0, 2.0])).verdict == "spr"  # 1e-15 / (s + 2)
    assert Plant.from_tf([1.0, 5.0], [1e14, 1e14]).d == pytest.approx(1e-14, rel=1e-12, abs=0)


def test_input_for_output_is_unit_invariant():
    """The zero-DC-gain test is relative: ``1e-13 / (s + 1)`` has a DC gain, an exact
    cancellation has none (and the message gives the value)."""
    for scale in (1e-13, 1e-20, 1e20):
        p = Plant([[-1.0]], [scale], [1.0], 0.0)
        assert p.input_for_output(2.0 * scale) == pytest.approx(2.0, rel=1e-12)
        env = bcast_env.parallel_env(plant=p, reference=10.0 * scale)
        assert env.reset(seed=0)[1]["agent_0"]["u_r"] == pytest.approx(10.0, rel=1e-12)
    cancel = Plant(np.diag([-1.0, -1.0]), [1.0, 1.0], [1.0, -1.0], 0.0)
    with pytest.raises(ValueError, match=r"DC gain G\(0\) = d - c A\^-1 b = 0 "):
        cancel.input_for_output(1.0)


def test_zero_dc_gain_test_is_relative_to_the_rounding_of_a_inverse_b():
    """A well-determined small G(0) behind a large d is a DC gain; an exact zero at s = 0
    that rounding in an ill-conditioned A leaves at 1e-21 is not."""
    big_d = Plant.from_tf([1e6, 1.0], [1.0, 1e6])  # G(0) = 1e-6, d = 1e6
    assert big_d.input_for_output(1e-6) == pytest.approx(1.0, rel=1e-4)
    roots = [
        -71.16582919713773,
        -49.06659032462287,
        -959.4551203494718,
        -8549.56268257887,
        -100.76795557168437,
    ]
    zero_at_0 = Plant.from_tf([0.142, 1.901, 2.205, 0.075, 0.0], np.poly(roots))
    assert zero_at_0.dc_gain != 0.0  # rounding: 1.3e-21
    with pytest.raises(ValueError, match=r"is 0 to working precision .*cond\(A\) = 2\.89e\+12"):
        zero_at_0.input_for_output(1.0)


def test_a_well_determined_dc_gain_is_accepted_in_any_state_coordinates():
    """1/(s+1) + 1e8/(s+1e8), realised diagonally: G(0) = 2 exactly, cond(A) = 1e8."""
    p = Plant(np.diag([-1.0, -1e8]), [1.0, 1.0], [1.0, 1e8], 0.0)
    assert p.input_for_output(2.0) == pytest.approx(1.0, rel=1e-15)


def _modal_response(poles, residues, u, dt):
    """The exact ZOH samples of ``sum_i r_i / (s - p_i)`` (one decoupled mode per pole)."""
    a = np.exp(poles * dt)
    g = np.expm1(poles * dt) / poles
    x = np.zeros(len(poles))
    y = np.empty(len(u))
    for k, uk in enumerate(u):
        y[k] = residues @ x
        x = a * x + g * uk
    return y


@pytest.mark.parametrize("n", [8, 10, 12, 20])
def test_a_high_order_transfer_function_is_a_usable_plant(n):
    """``sum_i 1 / (s + p_i)``, ``p_i`` evenly in [1, 15 n] 1/s, from ``Plant.from_tf``: SPR, with
    its DC gain ``sum 1/p_i`` (the companion form's cond(A) is 5.6e12 at n = 8, kept as it is
    but with no Lyapunov bound on |e| but in balanced coordinates; 9.6e16 at n = 10 and 5e60
    at n = 20, balanced: refused before as "singular or too ill-conditioned"), an env builds,
    and its output matches the exact modal ZOH response to 1e-12 (the unbalanced form is
    5e-10 off at n = 12)."""
    import scipy.signal

    poles = -np.linspace(1.0, 15.0 * n, n)
    num, den = scipy.signal.invres(np.ones(n), poles, [])
    p = Plant.from_tf(num, den)
    assert check_spr(p).is_spr
    assert p.dc_gain == pytest.approx(np.sum(-1.0 / poles), rel=1e-13)
    w = np.logspace(-1, 4, 11)
    want = scipy.signal.freqs(num, den, w)[1]
    np.testing.assert_allclose(p.transfer(1j * w), want, rtol=1e-13)
    env = bcast_env.parallel_env(plant=p, reference=2.0, n_agents=4, u_max=2.0, dt=1e-3, t_final=0.2)
    pol = bcast_env.policies.Integral(gains=[5.0, 4.0, 3.0, 2.0], u_max=2.0)
    traj = bcast_env.rollout(env, pol, seed=0)
    y = _modal_response(poles, np.ones(n), traj.u.sum(axis=1), 1e-3)
    np.testing.assert_allclose(traj.y, y, rtol=0, atol=1e-12)


def test_a_badly_scaled_realisation_is_refused_naming_the_cure():
    """A companion form of order 16 given as ``Plant(A, b, c)`` (not through from_tf):
    cond(A) = 4e39 from the scaling of its states alone (4.9e3 balanced). Its A^-1 b is
    exact, but simulated in these coordinates its output was 3 % off the exact modal ZOH
    response (measured at dt = 1e-4 s), so it is refused as before, with the balancing
    that cures it (run as the message writes it, on tf2ss's column ``b`` and row ``c``); the
    balanced plant tracks the exact response to 1e-12."""
    import re

    import scipy.signal

    poles = -np.linspace(1.0, 200.0, 16)
    num, den = scipy.signal.invres(np.ones(16), poles, [])
    A, b, c, d = scipy.signal.tf2ss(num, den)
    p = Plant(A, b[:, 0], c[0], float(d[0, 0]))
    assert np.linalg.cond(p.A) > 1e39
    scaled = r"A is badly scaled \(cond\(A\) = 4.\d+e\+39 > 1e14, but 4.\d+e\+03"
    with pytest.raises(ValueError, match=scaled):
        p.input_for_output(1.0)
    with pytest.raises(ValueError, match="badly scaled"):
        bcast_env.parallel_env(plant=p, reference=2.0, n_agents=4, u_max=2.0, dt=1e-4, t_final=0.01)
    with pytest.raises(ValueError) as refused:
        Plant(A, b, c, float(d[0, 0])).input_for_output(1.0)  # tf2ss's column b and row c, as given
    # the cure as the message writes it, run on those arrays
    cure = re.search(r"balance the realisation \((.*)\: the same", str(refused.value)).group(1)
    *steps, last = cure.split("; ")
    scope = {"np": np, "scipy": scipy, "Plant": Plant, "A": A, "b": b, "c": c, "d": float(d[0, 0])}
    for statement in steps:
        exec(statement, scope)
    q = eval(last, scope)
    np.testing.assert_array_equal(q.A, scope["A2"])
    assert q.dc_gain == pytest.approx(np.sum(-1.0 / poles), rel=1e-14)
    env = bcast_env.parallel_env(plant=q, reference=2.0, n_agents=4, u_max=2.0, dt=1e-4, t_final=0.05)
    traj = bcast_env.rollout(env, bcast_env.policies.Integral(gains=[5.0, 4.0, 3.0, 2.0], u_max=2.0), seed=0)
    y = _modal_response(poles, np.ones(16), traj.u.sum(axis=1), 1e-4)
    np.testing.assert_allclose(traj.y, y, rtol=0, atol=1e-12)


def test_the_dc_gain_tolerance_is_the_lu_backward_error_bound():
    """The tolerance of :meth:`Plant.input_for_output` (``10 n eps (|d| + |c|.|x| + |c A^-1|
    P|L||U| |x|)``, ``x = -A^-1 b``) from the cached LU factor equals the formula written
    with ``scipy.linalg.lu``'s explicit ``P, L, U`` (to the 3 digits the message prints), on
    an A whose pivoting is a 4-cycle: a wrong unpacking of LAPACK's interchanges (none, or
    inverted), ``A`` for ``A^T`` in ``c A^-1`` or ``|L|`` left out each move it by 30 % or more."""
    import re

    rng = np.random.default_rng(4)
    A = rng.standard_normal((4, 4)) * np.array([[1.0], [1e3], [1e-2], [30.0]]) - 40.0 * np.eye(4)
    b = rng.standard_normal(4)
    c = rng.standard_normal(4)
    c = c / (c @ np.linalg.solve(A, b))  # c A^-1 b = 1 = d: G(0) = 0 up to rounding
    P, L, U = scipy.linalg.lu(A)
    assert not np.array_equal(P @ P, np.eye(4))  # not an involution: inverting P is seen
    with pytest.raises(ValueError, match="is 0 to working precision") as info:
        Plant(A, b, c, 1.0).input_for_output(1.0)
    tol = float(re.search(r"within ([0-9.e+-]+)", str(info.value)).group(1))
    x = -np.linalg.solve(A, b)
    solve = np.abs(np.linalg.solve(A.T, c)) @ (P @ (np.abs(L) @ (np.abs(U) @ np.abs(x))))
    want = 10 * 4 * np.finfo(np.float64).eps * (1.0 + np.abs(c) @ np.abs(x) + solve)
    assert tol == pytest.approx(want, rel=5e-3, abs=0)


def test_plant_takes_array_likes_and_says_so_in_its_hints():
    """``Plant([[-1.0]], [1.0], [1.0])`` is typed as accepted (``ArrayLike``, not the stored
    ``ndarray``, which made a type checker refuse lists), stored read-only float64; the
    dataclass's ``replace`` and pickling keep working."""
    import dataclasses
    import pickle
    import typing

    hints = typing.get_type_hints(Plant.__init__)
    assert all(hints[k] == np.typing.ArrayLike for k in ("A", "b", "c")) and hints["d"] is float
    p = Plant([[-2.0]], [1.0], [3.0], 0.5)
    assert p.A.dtype == np.float64 and not p.A.flags.writeable
    assert p.dc_gain == pytest.approx(2.0, rel=1e-15)  # 0.5 + 3 / 2
    q = dataclasses.replace(p, d=0.0)
    assert q.dc_gain == pytest.approx(1.5, rel=1e-15) and q._cache is not p._cache
    assert pickle.loads(pickle.dumps(p)).dc_gain == pytest.approx(2.0, rel=1e-15)


def test_from_lti_takes_scipy_and_python_control_systems():
    """Each form of the paper's plant (12) gives its transfer function (to rounding); the env
    takes a scipy system as its plant directly, with the trajectory of Plant.from_tf's."""
    import scipy.signal as sg

    from bcast_env.policies import ASC

    num, den = [75.0, 4900.0], [1.0, 98.0, 4900.0]
    ref = Plant.from_tf(num, den)
    P = Plant.paper()
    s = 1j * np.array([0.1, 10.0, 70.0, 1e3])
    tf = sg.TransferFunction(num, den)
    z, p, k = sg.tf2zpk(num, den)

    class ControlTF:  # python-control's TransferFunction: num[out][in], dt = 0 continuous
        __module__ = "control.xferfcn"
        dt = 0

        def __init__(self):
            self.num, self.den = [[np.array(num)]], [[np.array(den)]]

    class ControlSS:
        __module__ = "control.statesp"
        dt = 0
        A, B, C, D = P.A, P.b[:, None], P.c[None, :], np.zeros((1, 1))

    for system in (
        tf,
        sg.StateSpace(P.A, P.b[:, None], P.c[None, :], [[0.0]]),
        sg.ZerosPolesGain(z, p, k),
        ControlTF(),
        ControlSS(),
    ):
        plant = Plant.from_lti(system)
        np.testing.assert_allclose(
            plant.transfer(s), ref.transfer(s), rtol=1e-12, err_msg=type(system).__name__
        )
    assert Plant.from_lti(tf) == ref  # a transfer function goes through from_tf: the same plant
    env = bcast_env.parallel_env(plant=tf, t_final=0.05)
    assert env.plant == ref
    a = bcast_env.rollout(env, ASC.paper())
    b = bcast_env.rollout(bcast_env.parallel_env(plant=ref, t_final=0.05), ASC.paper())
    np.testing.assert_array_equal(a.y, b.y)
    assert bcast_env.parallel_env(plant=ControlTF(), t_final=0.05).plant == ref
    # a direct term: 1 + 1 / (s + 1) = (s + 2) / (s + 1) in each form, d = 1, G(0) = 2
    expected = (s + 2.0) / (s + 1.0)
    for system in (
        sg.StateSpace([[-1.0]], [[1.0]], [[1.0]], [[1.0]]),
        sg.TransferFunction([1.0, 2.0], [1.0, 1.0]),
        sg.ZerosPolesGain([-2.0], [-1.0], 1.0),
    ):
        plant = Plant.from_lti(system)
        assert plant.d == pytest.approx(1.0, rel=1e-12), type(system).__name__
        assert plant.dc_gain == pytest.approx(2.0, rel=1e-12), type(system).__name__
        np.testing.assert_allclose(plant.transfer(s), expected, rtol=1e-12, err_msg=type(system).__name__)


def test_from_lti_refuses_discrete_mimo_and_other_objects():
    import scipy.signal as sg

    from bcast_env.validation import ParameterTypeError

    with pytest.raises(ValueError, match=r"continuous-time .* dt = 0.1"):
        Plant.from_lti(sg.dlti([1.0], [1.0, -0.5], dt=0.1))
    with pytest.raises(ValueError, match=r"one input and one output \(SISO\)"):
        Plant.from_lti(sg.StateSpace(-np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2))))
    with pytest.raises(ParameterTypeError, match="got str"):
        Plant.from_lti("1/(s+1)")
    with pytest.raises(ValueError, match="the gain must be real"):
        Plant.from_lti(sg.ZerosPolesGain([], [-1.0], 1 + 1j))
    P = Plant.paper()
    with pytest.raises(ValueError, match=r"got B \(1, 2\)"):  # a transposed B is not read as a column
        Plant.from_lti(type("SS", (), {"A": P.A, "B": P.b[None, :], "C": P.c[None, :], "D": 0.0})())

    class Control:  # python-control's timebase: None (unspecified) and 0 continuous, True or dt > 0 discrete
        __module__ = "control.statesp"
        A, B, C, D = P.A, P.b[:, None], P.c[None, :], np.zeros((1, 1))

        def __init__(self, dt):
            self.dt = dt

    for dt in (None, 0, 0.0, np.asarray(0.0)):
        assert Plant.from_lti(Control(dt)) == P
    for dt in (True, 0.01):
        with pytest.raises(ValueError, match="continuous-time"):
            bcast_env.parallel_env(plant=Control(dt))
    static = Control(0)
    static.A, static.B, static.C = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
    with pytest.raises(ValueError, match="at least one state"):
        Plant.from_lti(static)
    with pytest.raises(ValueError, match="continuous-time"):  # a scipy dlti given to the env
        bcast_env.parallel_env(plant=sg.dlti([1.0], [1.0, -0.5], dt=0.1))

    class MyLti(sg.TransferFunction):  # a subclass of scipy's lti is taken as one
        __module__ = "mylab.models"

    assert bcast_env.parallel_env(plant=MyLti([75.0, 4900.0], [1.0, 98.0, 4900.0])).plant == Plant.from_tf(
        [75.0, 4900.0], [1.0, 98.0, 4900.0]
    )
    with pytest.raises(ParameterTypeError, match=r"plant must be a bcast_env.Plant .* got tuple"):
        bcast_env.parallel_env(plant=([1.0], [1.0, 1.0]))


@pytest.mark.requires_control
def test_python_control_systems_are_taken_by_every_function_that_takes_a_plant():
    """python-control's own ``tf``, ``zpk`` and ``ss`` (not stand-ins): the plant, the env,
    ``check_spr``, the theory functions (the bias of (12), the error states, the storages and
    Theorem 1's defect) and the assumptions' checks give what the Plant of the same transfer
    function gives; discrete-time and MIMO systems are refused by name."""
    import control

    from bcast_env import theory
    from bcast_env.policies import ASC

    num, den = [75.0, 4900.0], [1.0, 98.0, 4900.0]  # the paper's plant (12)
    ref = Plant.from_tf(num, den)
    s = 1j * np.array([0.1, 10.0, 70.0, 1e3])
    G = control.tf(num, den)
    zpk = control.zpk([-4900.0 / 75.0], np.roots(den), 75.0)
    for system in (G, control.ss(G), zpk):
        plant = Plant.from_lti(system)
        np.testing.assert_allclose(plant.transfer(s), ref.transfer(s), rtol=1e-12, err_msg=repr(system))
    assert Plant.from_lti(G) == ref  # a transfer function goes through from_tf: the same plant
    env = bcast_env.parallel_env(plant=G, t_final=0.05)
    assert env.plant == ref
    np.testing.assert_array_equal(
        bcast_env.rollout(env, ASC.paper()).y,
        bcast_env.rollout(bcast_env.parallel_env(plant=ref, t_final=0.05), ASC.paper()).y,
    )
    assert bcast_env.check_spr(G).is_spr and bcast_env.check_spr(control.ss(G)).is_spr
    assert bcast_env.check_spr(G).min_re == bcast_env.check_spr(ref).min_re
    feedthrough = control.tf([1.0, 2.0], [1.0, 1.0])  # 1 + 1/(s+1), d = 1
    assert theory.asc_feedthrough_bias(feedthrough, 10.0, 0.0, 30.0, 12.0, 10.0) == (
        theory.asc_feedthrough_bias(Plant.from_tf([1.0, 2.0], [1.0, 1.0]), 10.0, 0.0, 30.0, 12.0, 10.0)
    )
    # the theory functions and the assumptions' checks take it too (they raised AttributeError)
    pol = ASC.paper()
    traj = bcast_env.rollout(env, pol)
    assert (
        theory.theorem1_defect(traj, G, pol).largest_rise
        == theory.theorem1_defect(traj, ref, pol).largest_rise
    )
    np.testing.assert_array_equal(theory.error_states(traj, G).x_end, theory.error_states(traj, ref).x_end)
    np.testing.assert_array_equal(theory.sampled_feedthrough(traj, G), theory.sampled_feedthrough(traj, ref))
    x = np.array([[0.1, -0.2], [1.0, 2.0]])
    np.testing.assert_array_equal(theory.plant_storage(G, x), theory.plant_storage(ref, x))
    from bcast_env import assumptions

    assumptions.check_assumption_1(G)
    assumptions.check_all(G, env.reference, env.u_min, env.u_max, (), 0.05)
    with pytest.raises(assumptions.AssumptionError, match="Assumption 1 violated"):
        assumptions.check_assumption_1(control.tf([1.0], [1.0, 3.0, 2.0]))  # relative degree 2
    with pytest.raises(ValueError, match=r"continuous-time .* dt = 0.1"):
        bcast_env.parallel_env(plant=control.tf([1.0], [1.0, -0.5], 0.1))
    with pytest.raises(ValueError, match=r"one input and one output \(SISO\)"):
        bcast_env.check_spr(control.tf([[[1.0], [1.0]]], [[[1.0, 1.0], [1.0, 2.0]]]))
    with pytest.raises(ParameterTypeError, match=r"error_states: plant must be a bcast_env.Plant"):
        theory.error_states(traj, "G")
