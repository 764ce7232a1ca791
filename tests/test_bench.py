"""bcast-bench end to end on a reduced suite; the stochastic controller's seeding."""

import json
import subprocess
import sys

import numpy as np
import pytest

import bcast_env
from bcast_env.policies import StochasticOnOff

pytest.importorskip("matplotlib")
pytest.importorskip("tqdm")
from baselines import bench, suite


def test_cli_reduced_suite_writes_json_table_and_figures(tmp_path, capsys):
    out = tmp_path / "b"
    rc = bench.main(["--scenario", "paper_condition_2", "--scenario", "assumption_3_violated",
                     "--policy", "asc", "--policy", "stochastic", "--out", str(out),
                     "--jobs", "1", "--seed", "3"])
    assert rc == 0
    data = json.loads((out / "results.json").read_text())
    runs = data["runs"]
    assert data["seed"] == 3 and len(runs) == 4
    for r in runs:
        assert {"scenario", "policy", "n_agents", "dt", "metrics", "seed"} <= set(r)
        assert r["n_agents"] == 10 and r["dt"] == 1e-4 and r["seed"] == 3
        mt = r["metrics"]
        assert mt["iae"] > 0 and len(mt["agents"]["mean_input"]) == 10
        assert all(0.0 <= f <= 1.0 for f in mt["agents"]["active_fraction"])
    c2 = next(r for r in runs if r["scenario"] == "paper_condition_2" and r["policy"] == "asc")
    fault_seg = c2["metrics"]["segments"][1]
    assert fault_seg["cause"] == "fault" and fault_seg["t0"] == pytest.approx(0.2)
    assert fault_seg["roles"]["off"][:5] == [0, 1, 2, 3, 4]  # the faulted agents
    assert fault_seg["oracle_active"] == [5, 6, 7, 8]  # cheapest healthy agents 6-9
    assert fault_seg["recovery_time_s"] is not None and fault_seg["recovery_time_s"] < 0.2
    # Assumption 3 violated: warned, saturated at m U_p = 30, no crash and no oracle
    a3 = next(r for r in runs if r["scenario"] == "assumption_3_violated" and r["policy"] == "asc")
    assert any("Assumption 3" in w for w in a3["warnings"])
    seg = a3["metrics"]["segments"][0]
    assert seg["roles"]["on"] == list(range(10)) and seg["oracle_gap"] is None
    assert a3["metrics"]["final_abs_error"] == pytest.approx(5.0, abs=1e-3)  # y = 30, y_r = 35
    table = (out / "results.md").read_text()
    assert "| paper_condition_2 | asc | 10 |" in table
    assert (out / "fig8_asc_condition2.png").stat().st_size > 10_000
    assert (out / "oracle_gap.png").exists()
    printed = capsys.readouterr().out
    assert "| paper_condition_2 | stochastic | 10 |" in printed and "4 runs in" in printed


def test_cli_list_and_bad_names(capsys):
    assert bench.main(["--list"]) == 0
    listed = capsys.readouterr().out
    for name in list(suite.SCENARIOS) + [suite.STEP_SIZE_STUDY] + list(suite.POLICIES):
        assert name in listed
    with pytest.raises(SystemExit) as info:
        bench.main(["--scenario", "nope"])
    assert info.value.code == 2


def test_module_entry_point_lists():
    res = subprocess.run([sys.executable, "-m", "baselines.bench", "--list"], capture_output=True,
                         text=True, timeout=60, check=False)
    assert res.returncode == 0 and "step_size_study" in res.stdout


def test_step_size_study_ripple_shrinks_with_dt_for_asc():
    """ASC's chatter is first order in dt (policies act on the latest error): measured ripple
    0.669, 0.0751, 0.0113 and mean |e| 0.121, 0.0122, 0.00122 at dt = 1e-3, 1e-4, 1e-5 s (the
    old ordering, u_k = sigma(phi_k), gave ripples 3.37, 0.316, 0.0457)."""
    recs = suite.step_size_study("asc", step_sizes=(1e-3, 1e-4, 1e-5))
    ripple = np.array([r["metrics"]["ripple"] for r in recs])
    mean_e = np.array([r["metrics"]["mean_abs_error_steady"] for r in recs])
    assert ripple[0] > 3 * ripple[1] > 9 * ripple[2]
    dts = np.array([1e-3, 1e-4, 1e-5])
    assert np.all((ripple / dts > 500) & (ripple / dts < 1700)), ripple / dts  # 669, 751, 1130
    np.testing.assert_allclose(mean_e / dts, 121.0, rtol=0.15)  # 121, 122, 122
    assc = suite.step_size_study("assc", step_sizes=(1e-4,))
    assert assc[0]["metrics"]["ripple"] < 1e-4 * ripple[1]


@pytest.mark.parametrize("policy", ["integral", "integral_free"])
def test_step_size_study_integral_variants_do_not_chatter(policy):
    recs = suite.step_size_study(policy)  # its short sweep, suite.STUDY_POLICIES
    assert [r["dt"] for r in recs] == list(suite.SMOOTH_STEP_SIZES)
    for r in recs:  # measured <= 7e-9 (rounding level) at every dt
        assert r["metrics"]["ripple"] < 1e-7 and sum(r["metrics"]["starts_stops_steady"]) == 0


def test_stochastic_controller_is_seeded():
    cfg = bcast_env.scenarios.paper_condition_1(t_final=0.1)

    def run(seed):
        return bcast_env.rollout(bcast_env.parallel_env(**cfg), StochasticOnOff.paper(), seed=seed)

    a, b, c = run(11), run(11), run(12)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.u, c.u)
    assert a.phi is None
    assert set(np.unique(a.u)) <= {0.0, 3.0}


def test_stochastic_switching_rates_follow_the_error():
    pol = StochasticOnOff(n_agents=4000, gain_on=10.0, gain_off=5.0, dt=1e-3)
    pol.reset(seed=0)
    pol.act_array(np.array([2.0]))  # OFF -> ON with p = 1 - exp(-10 * 2 * 1e-3) = 0.0198
    on = pol.on[0]
    assert on.mean() == pytest.approx(-np.expm1(-0.02), abs=0.007)
    pol.act_array(np.array([0.0]))  # no error, no switching
    np.testing.assert_array_equal(pol.on[0], on)
    with pytest.raises(ValueError, match="gain_on must be a finite number >= 0"):
        StochasticOnOff(gain_on=-1.0)
