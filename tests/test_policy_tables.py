"""The policies' per-agent parameters laid out in the phases' shape (``BroadcastPolicy._laid_out``):
the same bits as the broadcast formulas, for one copy and for many, and the tables follow every
change of gains, bounds and ``dt``."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from bcast_env.policies import ASC, ASSC, Integral
from bcast_env.policies import base as policy_base


def _switching_step(pol, phi, e):
    """(8)/(10) with (9) written as the broadcast formula: ``phi + dt K(phi, e) e``."""
    nxt = phi + pol.dt * pol.gain(phi, e) * e
    return nxt if pol.phi_limit is None else np.clip(nxt, -pol.phi_limit, pol.phi_limit)


def _switching_output(pol, phi):
    if isinstance(pol, ASSC):  # (10), (17)
        frac = np.clip((phi - pol.phi_n) / (pol.phi_p - pol.phi_n), 0.0, 1.0)
        return pol.u_min + (pol.u_max - pol.u_min) * frac
    return np.where(phi > 0, pol.u_max, pol.u_min)  # (8)


def _integral_step(pol, phi, e):  # (11)
    nxt = phi + pol.dt * pol.gains * e
    return np.clip(nxt, pol.u_min, pol.u_max) if pol.anti_windup else nxt


def _same_bits(a, b):
    return a.shape == b.shape and np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))


def _policies(m, n_envs=1):
    spread = np.linspace(1.0, 2.0, m)
    rows = np.random.default_rng(m + n_envs).uniform(1.0, 2.0, (n_envs, m))  # per-copy gains
    return [
        ASC.paper(m, dt=1e-4),
        ASC(rows, 1.4 * rows, rows, dt=1e-4),
        ASC(rows[:1], 1.2 * rows[:1], 1.1 * rows[:1], dt=1e-4),  # one row for every copy
        ASSC(rows, 1.3 * rows, dt=1e-4, phi_limit=1.0),
        ASC.paper_limited(m, dt=1e-4),
        ASSC.paper(m, dt=1e-4),
        ASSC(spread, 1.3 * spread, u_min=-1.0, u_max=2.0, phi_n=-0.025, phi_p=0.05, dt=3e-5),
        Integral.paper(m, dt=1e-4),
        Integral.paper_free(m, dt=1e-4),
    ]


@pytest.mark.parametrize("m", [1, 10, 300])  # 300 agents: rows long enough, no tables
@pytest.mark.parametrize("n_envs", [1, 7, 1000])
def test_advance_and_output_keep_the_bits_of_the_broadcast_formulas(m, n_envs):
    rng = np.random.default_rng(m * 1000 + n_envs)
    for pol in _policies(m, n_envs):
        for e_shape in ((n_envs,), (n_envs, m)):
            phi = rng.standard_normal((n_envs, m)) * 0.05
            phi[:, 0] = 0.0  # phi = 0 and -0 take the lower gain (phi e = 0)
            phi[-1, -1] = -0.0
            e = rng.standard_normal(e_shape) * 10.0 ** rng.uniform(-3, 2, e_shape)
            e[0] = -0.0
            e_b = e[:, None] if e.ndim == 1 else e
            if isinstance(pol, Integral):
                want_phi, want_u = _integral_step(pol, phi, e_b), np.clip(phi, pol.u_min, pol.u_max)
            else:
                want_phi, want_u = _switching_step(pol, phi, e_b), _switching_output(pol, phi)
            assert _same_bits(pol.advance(phi, e), want_phi), (type(pol).__name__, e_shape)
            assert _same_bits(pol.output(phi), want_u), (type(pol).__name__, e_shape)


@pytest.mark.parametrize("cls", [ASC, ASSC, Integral])
def test_a_batch_acts_as_its_copies_alone(cls):
    """N copies (tables) give each copy the bits one copy (no tables) gives, over 300 steps."""
    n_envs, m = 64, 10
    rng = np.random.default_rng(3)
    errors = rng.standard_normal((300, n_envs)) * 5.0
    batch = cls.paper(m, dt=1e-4)
    batch.reset(n_envs=n_envs)
    u_batch = np.stack([batch.act_array(e) for e in errors])
    for i in (0, 17, 63):
        one = cls.paper(m, dt=1e-4)
        one.reset(n_envs=1)
        u_one = np.stack([one.act_array(e[i : i + 1]) for e in errors])
        assert _same_bits(u_one[:, 0], u_batch[:, i])
        assert _same_bits(one.phi[0], batch.phi[i])


def _frozen(value, m):
    a = np.full(m, float(value))
    a.setflags(write=False)
    return a


def test_the_tables_follow_every_change_of_gains_bounds_ramp_and_dt():
    """Each change comes after a step that filled the tables, and the results follow it."""
    n_envs, m = 50, 10
    rng = np.random.default_rng(4)
    phi, e = rng.standard_normal((n_envs, m)) * 0.03, rng.standard_normal(n_envs)
    e_b = e[:, None]

    def check(pol):
        if isinstance(pol, Integral):
            assert _same_bits(pol.advance(phi, e), _integral_step(pol, phi, e_b))
        else:
            assert _same_bits(pol.advance(phi, e), _switching_step(pol, phi, e_b))
            assert _same_bits(pol.output(phi), _switching_output(pol, phi))

    for pol in (ASC.paper(m, dt=1e-4), ASSC.paper(m, dt=1e-4)):
        pol.reset(n_envs=n_envs)
        check(pol)
        before = (pol.advance(phi, e), pol.output(phi))
        k = rng.uniform(1.0, 2.0, (n_envs, m))  # per-copy gains, as a learner sets them
        pol.set_gains(k, 1.5 * k, 1.2 * k)
        check(pol)
        assert not np.array_equal(pol.advance(phi, e), before[0])
        pol.reset(n_envs=n_envs, dt=2e-4)
        check(pol)
        pol.u_max = _frozen(5.0, m)  # replaced
        check(pol)
        assert pol.output(phi).max() == 5.0
        if isinstance(pol, ASSC):
            pol.phi_n, pol.phi_p = _frozen(-0.01, m), _frozen(0.02, m)
            check(pol)
        writable = np.full(m, 6.0)  # a writable array is never laid out: in-place changes count
        pol.u_max = writable
        check(pol)
        writable[:] = 7.0
        check(pol)
        assert pol.output(phi).max() == 7.0
    pol = Integral.paper(m, dt=1e-4)
    pol.reset(n_envs=n_envs)
    check(pol)
    pol.reset(n_envs=n_envs, dt=3e-4)
    check(pol)
    pol.gains = _frozen(4.0, m)
    check(pol)


def test_a_copied_policy_keeps_tables_of_its_own_parameters():
    n_envs, m = 20, 10
    rng = np.random.default_rng(6)
    phi, e = rng.standard_normal((n_envs, m)) * 0.03, rng.standard_normal(n_envs)
    original = ASC.paper(m, dt=1e-4)
    original.reset(n_envs=n_envs)
    first = original.advance(phi, e)
    twin = copy.deepcopy(original)
    assert _same_bits(twin.advance(phi, e), first)
    k = rng.uniform(1.0, 2.0, (n_envs, m))
    twin.set_gains(k, 2.0 * k, k)
    assert _same_bits(twin.advance(phi, e), _switching_step(twin, phi, e[:, None]))
    assert _same_bits(original.advance(phi, e), first)


def test_a_subclass_gain_drives_the_phase():
    """A subclass that overrides gain() (eq. 9) integrates its own gain."""

    class DoubleGain(ASC):
        def gain(self, phi, e):
            return 2.0 * super().gain(phi, e)

    n_envs, m = 8, 10
    rng = np.random.default_rng(7)
    phi, e = rng.standard_normal((n_envs, m)) * 0.03, rng.standard_normal(n_envs)
    plain, double = ASC.paper(m, dt=1e-4), DoubleGain(**_paper_kwargs(m))
    np.testing.assert_allclose(double.advance(phi, e) - phi, 2.0 * (plain.advance(phi, e) - phi), rtol=1e-12)


def _paper_kwargs(m):
    return {**ASC._paper_kwargs(m, {}), "dt": 1e-4}


@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning")  # numpy's note on np.matrix
def test_errors_of_array_subclasses_are_read_as_arrays():
    """``e`` as ``np.matrix`` or a masked array is converted to a plain array, as before: the
    matrix acts as (N, 1), the masked array's hidden inf is refused."""
    pol = ASC.paper(10, dt=1e-4)
    pol.reset(n_envs=4)
    want = ASC.paper(10, dt=1e-4)
    want.reset(n_envs=4)
    e = np.array([[1.0], [-2.0], [0.5], [3.0]])
    assert _same_bits(pol.act_array(np.asmatrix(e)), want.act_array(e))
    with pytest.raises(ValueError, match="e must be finite"):
        pol.act_array(np.ma.masked_invalid(np.array([1.0, np.inf, 2.0, 3.0])))


def test_per_copy_gains_are_read_only():
    """The tables compare the gains by identity, so the gains cannot change in place; set_gains
    (which checks eq. 9) replaces them."""
    pol = ASC.paper(10, dt=1e-4)
    pol.reset(n_envs=3)
    k = np.full((3, 10), 2.0)
    pol.set_gains(k, 3.0 * k, k)
    assert k.flags.writeable  # the caller's array is copied, not frozen
    for name in ("k_lower", "k_upper_on", "k_upper_off", "u_min", "u_max"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(pol, name)[0] = 1.0


def _held_floats(pol):
    return sum(t.size for _, _, tables in pol._tables.values() for t in tables)


def test_no_tables_above_the_memory_limit(monkeypatch):
    """Above ``_TABLE_FLOATS`` phases the parameters broadcast (the derived (m,) arrays are
    kept, no (N, m) copies), with the same bits as below it."""
    monkeypatch.setattr(policy_base, "_TABLE_FLOATS", 100)
    rng = np.random.default_rng(5)
    below, above = ASC.paper(10, dt=1e-4), ASC.paper(10, dt=1e-4)
    phi_small, e_small = rng.standard_normal((10, 10)) * 0.01, rng.standard_normal(10)
    phi_big = np.concatenate([phi_small, rng.standard_normal((5, 10))])
    e_big = np.concatenate([e_small, rng.standard_normal(5)])
    u_small = below.advance(phi_small, e_small)
    u_big = above.advance(phi_big, e_big)
    assert _held_floats(below) == 3 * 100 and _held_floats(above) == 3 * 10  # dt times 3 gains
    assert _same_bits(u_small, u_big[:10])
    below.reset(n_envs=1)  # a reset lets go of the tables of the last batch
    assert _held_floats(below) == 0


@pytest.mark.parametrize("m", [3, 10, 300])
def test_one_copy_with_one_error_keeps_the_bits_of_the_broadcast_formula(m):
    """One copy whose agents all receive one error (the single env's case) chooses the gain by
    one comparison against the threshold of :func:`_product_threshold` instead of the sign of
    ``phi e``; the phases are the broadcast formula's to the bit, for errors of every size
    (down to subnormals, where ``phi e`` underflows to -0.0 and takes the lower gain) and
    phases at and around each threshold, zeros of both signs included."""
    from bcast_env.policies.switching import _product_threshold

    rng = np.random.default_rng(m)
    sizes = [3.0, 0.6, 0.5, 0.4, 1e-3, 1e-150, 1e-300, 1e-310, 5e-324]
    for pol in _policies(m)[:7]:  # the switching policies (one copy: the first rows)
        for size in sizes:
            for e in (size, -size):
                t = _product_threshold(size)
                near = [t, np.nextafter(t, 0.0), np.nextafter(t, 1.0), 2.0 * t, 0.0, -0.0]
                phi = rng.standard_normal((1, m)) * 0.05
                picks = rng.choice(len(near), m)
                signs = rng.choice([-1.0, 1.0], m)
                mixed = np.where(rng.random(m) < 0.6, signs * np.array(near)[picks], phi[0])
                phi = mixed[None, :]
                want = _switching_step(pol, phi, np.array([[e]]))
                assert _same_bits(pol.advance(phi, np.array([e])), want), (type(pol).__name__, e)
    for size in sizes:  # the threshold: the smallest positive double with a nonzero product
        t = _product_threshold(size)
        below = float(np.nextafter(t, 0.0))
        assert t * size != 0.0 and (below == 0.0 or below * size == 0.0), size
