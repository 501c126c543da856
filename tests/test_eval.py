"""Evaluation and ablation: metrics, paired noise, resume, the quick ablate, plots and errors."""

import numpy as np
import pandas as pd
import pytest
from cli_run import run_cli

from asnmpc.analysis.tables import paired_bootstrap, summarize, verdict
from asnmpc.errors import UserError
from asnmpc.sim.metrics import summarize as run_summary

FAST = ["sim.duration_s=4"]


def test_metrics_on_a_synthetic_log():
    t = np.arange(1000) * 0.02
    e_lat = np.sin(2 * np.pi * t / 4.0)  # whole periods
    log = pd.DataFrame({"t": t, "e_lat": e_lat, "e_v": -0.5 * np.ones(1000), "h": np.where(np.arange(1000) % 100 == 0, 1.5, 0.5),
                        "solve_ms": np.linspace(1, 2, 1000), "status": ["ok"] * 990 + ["infeasible"] * 6 + ["nan"] * 4})
    s = run_summary(log, "duration", 19.0, 0.02)
    assert s["max_abs_e_lat_m"] == pytest.approx(1.0, abs=1e-4)
    assert s["rms_e_lat_m"] == pytest.approx(1 / np.sqrt(2), rel=1e-3)
    # |sin| of a uniform phase: P(|sin| <= y) = 2 arcsin(y) / pi, so the 95th percentile is sin(0.95 pi / 2).
    assert s["p95_abs_e_lat_m"] == pytest.approx(np.sin(0.95 * np.pi / 2), rel=2e-3)
    assert s["max_abs_e_v_mps"] == 0.5
    assert s["infeasible_calls"] == 10 and s["calls_infeasible"] == 6 and s["calls_nan"] == 4
    assert s["constraint_violations"] == 10
    assert s["solve_ms_mean"] == pytest.approx(1.5)
    assert s["lap_completed"] and s["lap_time_s"] == 19.0


def test_paired_bootstrap_against_the_delta_method():
    """Seeds with a common difficulty (base spread 1-3 m) and a 10 % gain with 5 % seed-to-seed noise: the
    paired interval holds the true gain, has about the width of the delta method's normal interval, and is
    far narrower than an interval that ignored the pairing would be."""
    rng = np.random.default_rng(7)
    base = rng.uniform(1.0, 3.0, 40)
    other = base * (0.9 + 0.05 * rng.standard_normal(40))
    gain, lo, hi = paired_bootstrap(base, other, n=20_000)
    assert gain == pytest.approx(100 * (base.mean() - other.mean()) / base.mean())
    assert lo < 10.0 < hi
    # Delta method for g = 100 (1 - mean(o) / mean(b)) over paired seeds.
    r = other.mean() / base.mean()
    se = 100 * np.std(other - r * base, ddof=1) / np.sqrt(len(base)) / base.mean()
    assert hi - lo == pytest.approx(2 * 1.96 * se, rel=0.25)
    unpaired = 100 * np.sqrt(np.var(base, ddof=1) + np.var(other, ddof=1)) / np.sqrt(len(base)) / base.mean()
    assert hi - lo < 0.5 * 2 * 1.96 * unpaired
    assert np.isnan(paired_bootstrap(base[:1], other[:1])[1])


def test_recovery_of_the_inaccurate_assumptions_loss():
    """Seeds of common difficulty: the accurate assumption at d, the inaccurate one at d + 1 m, the
    estimate at d + 0.2 m (+- noise): 80 % of the loss won back, the interval around it; a seed that
    one of the three runs lacks is left out, and a controller without its base gets no row."""
    from asnmpc.analysis.tables import recovery

    rng = np.random.default_rng(3)
    d = rng.uniform(1.0, 2.0, 12)
    rows = []
    for seed in range(12):
        rows += [("ssnmpc", "accurate", d[seed], seed), ("ssnmpc", "inaccurate", d[seed] + 1.0, seed),
                 ("ssnmpc-est", "inaccurate", d[seed] + 0.2 + 0.05 * rng.standard_normal(), seed)]
    rows.append(("ssnmpc-est", "inaccurate", 9.0, 12))  # no ssnmpc runs for seed 12
    rows.append(("asnmpc-est", "inaccurate", 1.0, 0))  # no asnmpc
    rows += [("ssnmpc", "nominal", 0.5, 0), ("ssnmpc-est", "nominal", 0.5, 0)]  # not an inaccurate assumption: no row
    runs = pd.DataFrame(rows, columns=["controller", "scenario", "max_abs_e_lat_m", "seed"]).assign(track="monteblanco")
    runs["constraint_violations"] = runs.controller.map({"ssnmpc": 10.0, "ssnmpc-est": 4.0, "asnmpc-est": 0.0}) + (runs.scenario == "accurate")
    (r,) = recovery(runs).itertuples()
    assert (r.controller, r.reference, r.scenario, r.seeds) == ("ssnmpc-est", "ssnmpc", "inaccurate", 12)
    est = runs[(runs.controller == "ssnmpc-est") & (runs.scenario == "inaccurate") & (runs.seed < 12)].max_abs_e_lat_m.mean()
    assert r.gap_m == pytest.approx(1.0) and r.recovered_pct == pytest.approx(100 * (d.mean() + 1.0 - est))
    assert r.recovered_ci_lo < r.recovered_pct < r.recovered_ci_hi and r.recovered_ci_hi - r.recovered_ci_lo < 10
    assert (r.violations_inaccurate, r.violations_estimated, r.violations_accurate) == (10.0, 4.0, 11.0)


def run_row(controller: str, scenario: str, seed: int, max_abs_e_lat_m: float, constraint_violations: int = 0,
            track: str = "monteblanco", **extra) -> dict:
    """One synthetic row of a ``runs.csv``: the given values, every other metric at a fixed one."""
    return {"controller": controller, "scenario": scenario, "track": track, "seed": seed, "max_abs_e_lat_m": max_abs_e_lat_m,
            "rms_e_lat_m": 0.1, "p95_abs_e_lat_m": 0.1, "max_abs_e_v_mps": 1.0, "infeasible_calls": 0,
            "constraint_violations": constraint_violations, "solve_ms_mean": 1.0, "solve_ms_p99": 2.0, "lap_completed": True,
            "lap_time_s": 100.0, "stop_reason": "duration", **extra}


def test_summary_gain_is_paired_by_seed():
    runs = pd.DataFrame([
        run_row(c, "accurate", s, v, n, track="x")
        for c, vals, viol in (("ssnmpc", [1.0, 2.0], [3, 5]), ("asnmpc", [0.5, 1.0, 100.0], [4, 9, 1000]))
        for s, (v, n) in enumerate(zip(vals, viol))])
    sm = summarize(runs).set_index("controller")  # asnmpc's seed 2 has no ssnmpc partner: it must not count
    assert sm.loc["asnmpc", "improvement_max_e_lat_pct"] == pytest.approx(50.0)
    assert sm.loc["asnmpc", "violations_diff"] == pytest.approx(2.5)  # (1 + 4) / 2 more per run
    assert (sm.loc["asnmpc", "violations_diff_ci_lo"], sm.loc["asnmpc", "violations_diff_ci_hi"]) == pytest.approx((1.0, 4.0))
    assert np.isnan(sm.loc["ssnmpc", "improvement_max_e_lat_pct"]) and np.isnan(sm.loc["ssnmpc", "violations_diff"])
    assert (sm.loc["asnmpc", "verdict"], sm.loc["ssnmpc", "verdict"]) == ("trade-off", "")  # closer, but more violations
    # Against another reference the same pairs give the opposite difference and the gain of its means.
    sm = summarize(runs, reference="asnmpc").set_index("controller")
    assert sm.loc["ssnmpc", "improvement_max_e_lat_pct"] == pytest.approx(-100.0) and sm.loc["ssnmpc", "violations_diff"] == pytest.approx(-2.5)
    assert set(sm["reference"]) == {"asnmpc"} and np.isnan(sm.loc["asnmpc", "improvement_max_e_lat_pct"])
    assert sm["return_diff"].isna().all()  # runs without an episode return (an old folder)
    runs["episode_return"] = [10.0, 20.0, 12.0, 25.0, 999.0]
    sm = summarize(runs).set_index("controller")
    assert sm.loc["asnmpc", "return_diff"] == pytest.approx(3.5)  # (2 + 5) / 2, seed 2 unpaired
    assert (sm.loc["asnmpc", "return_diff_ci_lo"], sm.loc["asnmpc", "return_diff_ci_hi"]) == pytest.approx((2.0, 5.0))
    assert sm.loc["ssnmpc", "episode_return"] == pytest.approx(15.0) and np.isnan(sm.loc["ssnmpc", "return_diff"])


@pytest.mark.parametrize("tracking", [1, 0, -1])
@pytest.mark.parametrize("constraints", [1, 0, -1])
def test_the_verdict_on_both_axes(tracking, constraints):
    """Each of the nine cases, an axis better (+1), worse (-1) or its interval around zero (0), drawn as random
    intervals: the gain's interval above zero is better, the violations difference's below zero is."""
    expected = {(1, 1): "better", (1, 0): "better", (0, 1): "better", (0, 0): "no difference", (-1, -1): "worse",
                (-1, 0): "worse", (0, -1): "worse", (1, -1): "trade-off", (-1, 1): "trade-off"}[(tracking, constraints)]
    rng = np.random.default_rng(tracking * 3 + constraints + 4)

    def interval(sign: int) -> tuple[float, float]:
        lo, hi = np.sort(rng.uniform(0.01, 20.0, 2))
        return (lo, hi) if sign > 0 else (-hi, -lo) if sign < 0 else (-lo, hi)

    for _ in range(20):
        gain, diff = interval(tracking), interval(-constraints)
        assert verdict(*gain, *diff) == expected
    assert verdict(np.nan, np.nan, *diff) == ""


def test_paired_difference_interval_holds_the_mean_difference():
    """Over random paired samples the interval contains the mean difference, and its width is the normal
    theory's of the differences (paired), far below that of two independent samples of sd 3."""
    from asnmpc.analysis.tables import paired_difference

    rng = np.random.default_rng(3)
    for n in (10, 200):
        base = rng.normal(10, 3, n)
        other = base + 1.0 + rng.normal(0, 0.5, n)  # paired: the seed's shared part cancels
        d, lo, hi = paired_difference(base, other)
        assert d == pytest.approx(np.mean(other - base)) and lo < d < hi
    normal = 2 * 1.96 * np.std(other - base, ddof=1) / np.sqrt(n)
    assert hi - lo == pytest.approx(normal, rel=0.15) and hi - lo < 0.2 * 2 * 1.96 * np.sqrt(2) * 3 / np.sqrt(n)
    assert lo < 1.0 < hi


@pytest.mark.parametrize("variant", ["asnmpc-robust", "asnmpc-tracks"])
def test_the_report_judges_each_variant_agent_against_the_standard_one(tmp_path, variant):
    """Synthetic runs: the variant agent tracks 10 % closer under `inaccurate` with 3 fewer violations per run,
    on each seed; its section gives exactly that, and it is absent when the variant did not run."""
    from asnmpc.analysis.report import VARIANTS, write_report

    def run(c, sc, s, e, v):
        return run_row(c, sc, s, e, v, duration_s=110.0)

    e = [1.0, 1.5, 2.0, 1.2]
    runs = pd.DataFrame([run("asnmpc", "inaccurate", s, x, 10 + s) for s, x in enumerate(e)]
                        + [run(variant, "inaccurate", s, 0.9 * x, 7 + s) for s, x in enumerate(e)])
    runs["episode_return"] = np.where(runs.controller == variant, 21.5, 20.0)  # 1.5 more on every seed
    (tmp_path / "plots").mkdir()
    report = write_report(tmp_path, runs, summarize(runs)).read_text()
    assert f"## {VARIANTS[variant]} (`{variant}`) against the standard agent" in report
    assert report.count("against the standard agent") == 1
    assert ("| inaccurate | monteblanco | 4 | 1.425, 1.282 | 10.0 % [10.0, 10.0] | 11.5, 8.5 | -3.0 [-3.0, -3.0] | better | "
            "+1.5 [1.5, 1.5] |") in report
    alone = runs[runs.controller == "asnmpc"]
    assert "against the standard agent" not in write_report(tmp_path, alone, summarize(alone)).read_text()


def test_without_noise_a_run_does_not_depend_on_its_seed_so_one_seed_runs(tmp_path):
    """The noise is all a job's seed drives: without it, seeds 0 and 1 give the same log, for the static
    SNMPC and for an agent, so the plan keeps a noise-free group's lowest seed and every seed of a noisy one."""
    from asnmpc.experiments.evaluate import plan
    from asnmpc.experiments.jobs import Job, run_job, validate

    base = ["sim.duration_s=1"]
    jobs = validate(plan(["ssnmpc", "asnmpc"], ["nominal", "accurate"], ["oval"], 3, None), base)
    assert sorted((j.controller, j.scenario, j.seed) for j in jobs) == sorted(
        [(c, "nominal", 0) for c in ("ssnmpc", "asnmpc")] + [(c, "accurate", s) for c in ("ssnmpc", "asnmpc") for s in range(3)])
    for c in ("ssnmpc", "asnmpc"):
        logs = []
        for seed in (0, 1):
            run_job(Job(c, "nominal", "oval", seed), base, tmp_path / f"{c}{seed}")
            logs.append(pd.read_parquet(tmp_path / f"{c}{seed}" / "log.parquet").drop(columns=["solve_ms", "eval_ms", "qp_ms"]))
        pd.testing.assert_frame_equal(*logs)


def test_a_scenario_run_once_pairs_with_every_seed_of_the_other(tmp_path):
    """The nominal -> accurate change of the report: one noise-free run against 3 noisy seeds is the paired
    bootstrap of that run repeated against them, and the header says which scenario ran once."""
    from asnmpc.analysis.report import write_report
    from asnmpc.analysis.tables import with_interval

    def run(sc, s, e):
        return run_row("asnmpc", sc, s, e, 1, duration_s=110.0)

    accurate = [1.2, 1.5, 1.1]
    runs = pd.DataFrame([run("nominal", 0, 1.0)] + [run("accurate", s, e) for s, e in enumerate(accurate)])
    (tmp_path / "plots").mkdir()
    report = write_report(tmp_path, runs, summarize(runs)).read_text()
    gain, lo, hi = paired_bootstrap(np.ones(3), np.array(accurate))
    assert f"| aSNMPC degradation nominal -> accurate, Monteblanco | 2.8 % | {with_interval(-gain, -hi, -lo, unit=' %')} |" in report
    assert -gain == pytest.approx(100 * (np.mean(accurate) - 1.0)) and hi > lo
    assert "3 seed(s) per job (one for `nominal`: without noise a run does not depend on its seed)" in report


def test_fresh_seeds_run_the_noise_of_those_seeds(tmp_path):
    """``--first-seed 1 --seeds 1`` runs seed 1 alone, with the noise that seed 1 of ``--seeds 2`` has (the same
    run, bit for bit); a negative first seed is one clear error."""
    from asnmpc.experiments.evaluate import plan

    assert [j.seed for j in plan(["ssnmpc"], ["accurate"], ["oval"], 3, None, first_seed=10)] == [10, 11, 12]
    common = ["eval", "--track", "oval", "--controller", "ssnmpc", "--workers", "1", "sim.duration_s=2"]
    assert run_cli(*common, "--seeds", "2", f"paths.runs_dir={tmp_path / 'both'}").returncode == 0
    assert run_cli(*common, "--seeds", "1", "--first-seed", "1", f"paths.runs_dir={tmp_path / 'fresh'}").returncode == 0
    (both,), (fresh,) = (tmp_path / "both" / "eval").iterdir(), (tmp_path / "fresh" / "eval").iterdir()
    a, b = pd.read_csv(both / "runs.csv"), pd.read_csv(fresh / "runs.csv")
    assert list(b.seed) == [1] and a.loc[a.seed == 1, "max_abs_e_lat_m"].item() == b.max_abs_e_lat_m.item()
    assert a.loc[a.seed == 0, "max_abs_e_lat_m"].item() != b.max_abs_e_lat_m.item()
    bad = run_cli(*common, "--first-seed", "-1", f"paths.runs_dir={tmp_path / 'bad'}")
    assert bad.returncode == 2 and "--first-seed" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad").exists()


def test_a_policy_bound_to_one_controller_pairs_it_with_a_shipped_agent(tmp_path):
    """``--policy asnmpc-robust=FILE`` runs FILE as that controller only: bound to a copy of the ``both`` agent it
    runs what ``asnmpc`` runs, so the paired gain is exactly 0; a binding to a controller not evaluated is refused."""
    import shutil

    from asnmpc.experiments.agents import shipped_policy
    from asnmpc.experiments.evaluate import plan, policy_bindings

    copy = tmp_path / "candidate"
    copy.mkdir()
    for name in ("policy.zip", "layout.json"):
        shutil.copy(shipped_policy("both").parent / name, copy / name)
    args = ["eval", "--track", "oval", "--controller", "asnmpc", "--controller", "asnmpc-robust", "--seeds", "1", "--workers", "1",
            "--reference", "asnmpc", "--policy", f"asnmpc-robust={copy / 'policy.zip'}", "sim.duration_s=3", f"paths.runs_dir={tmp_path}"]
    r = run_cli(*args)
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "eval").iterdir()
    runs = pd.read_csv(folder / "runs.csv").set_index(["controller", "seed"])
    pd.testing.assert_series_equal(runs.loc["asnmpc", "max_abs_e_lat_m"], runs.loc["asnmpc-robust", "max_abs_e_lat_m"])
    summary = pd.read_csv(folder / "summary.csv").set_index("controller")
    assert summary.loc["asnmpc-robust", "improvement_max_e_lat_pct"] == 0.0
    jobs = plan(["asnmpc", "asnmpc-robust", "ssnmpc"], ["accurate"], ["oval"], 1, policy_bindings(["asnmpc-robust=x.zip"], ["asnmpc", "asnmpc-robust"]))
    assert [j.policy for j in jobs] == [None, "x.zip", None]
    assert [j.policy for j in plan(["asnmpc", "ssnmpc"], ["accurate"], ["oval"], 1, "y.zip")] == ["y.zip", None]
    oracles = ["asnmpc-oracle", "asnmpc-oracle-sampled-e_lat"]  # the oracle runs no policy
    assert [j.policy for j in plan(["asnmpc", *oracles], ["accurate"], ["oval"], 1, "y.zip")] == ["y.zip", None, None]
    with pytest.raises(UserError, match="asnmpc-oracle=x.zip"):
        policy_bindings(["asnmpc-oracle=x.zip"], ["asnmpc", "asnmpc-oracle"])
    bad = run_cli(*args[:-2], "--policy", "asnmpc-kappa=x.zip", f"paths.runs_dir={tmp_path / 'bad'}")
    assert bad.returncode == 2 and "--policy" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "bad").exists()


@pytest.mark.parametrize("adapts", [True, False])
def test_the_map_of_kappa_and_t_u_is_drawn_where_they_change(tmp_path, adapts):
    from asnmpc.experiments.evaluate import draw
    from asnmpc.experiments.jobs import Job

    n = 500
    t = np.arange(n) * 0.02
    runs = []
    for c in ("ssnmpc", "asnmpc"):
        kappa = np.where(t < 5.0, 0.4, 1.0 if adapts and c == "asnmpc" else 0.4)
        log = pd.DataFrame({"t": t, "x_pos": 30 * np.cos(t / 3), "y_pos": 30 * np.sin(t / 3), "e_lat": 0.1 * np.sin(t), "e_v": 0.0 * t,
                            "v_lon": 10 + 0 * t, "psi_dot": 0.3 + 0 * t, "a": 0 * t, "status": ["ok"] * n, "kappa": kappa, "n_u": 15 + 0 * t})
        job = Job(c, "accurate", "oval", 0)
        (tmp_path / "jobs" / job.key).mkdir(parents=True)
        log.to_parquet(tmp_path / "jobs" / job.key / "log.parquet")
        runs.append({"controller": c, "scenario": "accurate", "track": "oval", "seed": 0})
    names = {p.name for p in draw(tmp_path, pd.DataFrame(runs), [])}
    assert names == {f"accurate_oval_{k}.png" for k in ("deviations", "gg", "heatmap", "status", "boxplot")} | (
        {"accurate_oval_kappa_tu.png"} if adapts else set())
    assert {p.name for p in (tmp_path / "plots").iterdir()} == names


@pytest.fixture(scope="module")
def eval_folder(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    r = run_cli("eval", "--track", "oval", "--controller", "nmpc", "--controller", "ssnmpc", "--seeds", "2", "--workers", "2", *FAST, f"paths.runs_dir={root}")
    assert r.returncode == 0, r.stderr
    (folder,) = (root / "eval").iterdir()
    return folder, r.stdout


def test_eval_writes_tables_logs_and_plots(eval_folder):
    folder, stdout = eval_folder
    runs = pd.read_csv(folder / "runs.csv")
    assert list(runs.columns[:4]) == ["controller", "scenario", "track", "seed"]
    assert len(runs) == 4 and set(runs.controller) == {"nmpc", "ssnmpc"}
    summary = pd.read_csv(folder / "summary.csv")
    assert "improvement_max_e_lat_pct" in summary.columns
    pngs = sorted((folder / "plots").glob("*.png"))
    # No controller changes kappa or T_u here, so there is no map of them.
    assert {p.name.split("oval_")[1] for p in pngs} == {"deviations.png", "gg.png", "heatmap.png", "status.png", "boxplot.png"}
    assert all(p.stat().st_size > 5000 for p in pngs)
    assert "gain over ssnmpc" in stdout and "nmpc" in stdout


def test_the_episode_return_is_the_papers_reward_summed_over_the_runs_intervals(eval_folder):
    """Each SNMPC run's ``episode_return`` is Eq. 6 recomputed from its log: per interval of the agent's switching
    time, -A if a call was not ok, 0 if the true h exceeded 1 + tolerance, else A exp(-max |e_lat| / sigma_lat);
    the NMPC, which runs outside the environment, has none, and neither has its paired difference."""
    import yaml

    folder, stdout = eval_folder
    runs = pd.read_csv(folder / "runs.csv").set_index(["controller", "seed"])
    summary = pd.read_csv(folder / "summary.csv").set_index("controller")
    for seed in (0, 1):
        job = folder / "jobs" / f"ssnmpc__accurate__oval__s{seed}"
        cfg = yaml.safe_load((job / "config.yaml").read_text())
        rl, mpc = cfg["rl"], cfg["controller"]["mpc"]
        n = int(round(rl["switch_fraction"] * mpc["N"] * mpc["Ts"] / cfg["sim"]["dt"]))
        log = pd.read_parquet(job / "log.parquet")
        expected = 0.0
        for k in range(0, len(log), n):
            part = log.iloc[k : k + n]
            if (part.status != "ok").any():
                expected -= rl["reward_A"]
            elif not (part.h > 1 + cfg["sim"]["h_tolerance"]).any():
                expected += rl["reward_A"] * np.exp(-part.e_lat.abs().max() / rl["sigma_lat_m"])
        assert len(log) > n and runs.loc[("ssnmpc", seed), "episode_return"] == pytest.approx(expected, rel=1e-12)
        assert np.isnan(runs.loc[("nmpc", seed), "episode_return"])
    assert np.isnan(summary.loc["nmpc", "return_diff"]) and summary.loc["ssnmpc", "episode_return"] > 0
    assert "return difference" in stdout


def test_every_controller_faces_the_same_noise(eval_folder):
    folder, _ = eval_folder
    logs = {c: pd.read_parquet(folder / "jobs" / f"{c}__accurate__oval__s1" / "log.parquet") for c in ("nmpc", "ssnmpc")}
    noise = {c: (l["meas_v_lat"] - l["v_lat"]).to_numpy() for c, l in logs.items()}
    assert np.allclose(noise["nmpc"], noise["ssnmpc"], atol=1e-12)
    other = pd.read_parquet(folder / "jobs" / "nmpc__accurate__oval__s0" / "log.parquet")
    assert not np.allclose(noise["nmpc"], (other["meas_v_lat"] - other["v_lat"]).to_numpy())


def test_resume_skips_finished_jobs(eval_folder):
    folder, _ = eval_folder
    before = pd.read_csv(folder / "runs.csv")
    keep = folder / "jobs" / "nmpc__accurate__oval__s0" / "summary.json"
    redo = folder / "jobs" / "ssnmpc__accurate__oval__s1" / "summary.json"
    mtime = keep.stat().st_mtime_ns
    redo.unlink()
    r = run_cli("eval", "--track", "oval", "--controller", "nmpc", "--controller", "ssnmpc", "--seeds", "2", "--workers", "1", "--resume", str(folder), *FAST)
    assert r.returncode == 0, r.stderr
    assert keep.stat().st_mtime_ns == mtime and redo.is_file()
    after = pd.read_csv(folder / "runs.csv")
    pd.testing.assert_frame_equal(before.drop(columns=["solve_ms_mean", "solve_ms_p99"]), after.drop(columns=["solve_ms_mean", "solve_ms_p99"]))


def test_quick_ablate_end_to_end(quick_ablate):
    folder = quick_ablate
    runs = pd.read_csv(folder / "runs.csv")
    assert set(runs.track) == {"monteblanco", "modena"} and set(runs.scenario) == {"nominal", "accurate", "feasibility"}
    report = (folder / "report.md").read_text()
    feas = runs[runs.scenario == "feasibility"].groupby("controller").infeasible_calls.mean()
    for c, mean in feas.items():
        assert f"| {c} | monteblanco | {mean:.1f} |" in report
    assert "n/a (not run)" in report and "boxplot" in report  # no agent ran: its claims have no number


def test_static_grid_study_adds_the_tuned_pair(tmp_path):
    r = run_cli("ablate", "--quick", "--study", "static-grid", "--controller", "ssnmpc", "sim.duration_s=2", f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "ablate").iterdir()
    grid = folder / "grid"
    grid_runs = pd.read_csv(grid / "runs.csv")
    assert set(grid_runs.controller) == {"ssnmpc-k0-n5", "ssnmpc-k0-n25", "ssnmpc-k1-n5", "ssnmpc-k1-n25"}
    # The rule, computed here: fewest early stops, then fewest infeasible calls, then the smallest error.
    ranked = grid_runs.assign(early=grid_runs.stop_reason != "duration").sort_values(["early", "infeasible_calls", "max_abs_e_lat_m"])
    runs = pd.read_csv(folder / "runs.csv")
    tuned = sorted(set(runs.controller) - {"ssnmpc"})
    assert len(tuned) == 1 and tuned[0] in set(grid_runs.controller)
    assert "best static pair" in r.stdout
    assert f"tuned static SNMPC (kappa {tuned[0].split('-')[1][1:]}, n_u {tuned[0].split('-')[2][1:]})" in (folder / "report.md").read_text()
    table = pd.read_csv(grid / "grid.csv")
    assert sorted(zip(table.kappa, table.n_u)) == [(0.0, 5), (0.0, 25), (1.0, 5), (1.0, 25)]
    mean_e = grid_runs.groupby("controller").max_abs_e_lat_m.mean()
    assert np.allclose(table.sort_values(["kappa", "n_u"]).max_abs_e_lat_m, [mean_e[f"ssnmpc-k{k:g}-n{n}"] for k, n in [(0, 5), (0, 25), (1, 5), (1, 25)]])
    assert (grid / "plots" / "grid_map.png").stat().st_size > 5000 and (folder / "plots" / "pareto.png").stat().st_size > 5000
    pareto = pd.read_csv(folder / "pareto.csv")
    assert set(pareto[pareto.kind == "static grid"].controller) == set(grid_runs.controller) and "ssnmpc" in set(pareto.controller)
    assert "against the static front" in (folder / "report.md").read_text()
    assert tuned[0] == ranked.iloc[0].controller


def test_executor_local_pool_runs_jobs_in_parallel():
    from asnmpc.experiments.executor import run_all

    assert sorted(run_all(pow, [(2, 3), (3, 2), (4, 2)], "local", workers=2)) == [8, 9, 16]


@pytest.mark.ray
def test_ray_sweep_gives_the_local_pools_table(eval_folder, tmp_path):
    """The eval sweep of ``eval_folder`` (local pool) run again as Ray tasks on a local Ray."""
    pytest.importorskip("ray")
    folder, _ = eval_folder
    r = run_cli("eval", "--track", "oval", "--controller", "nmpc", "--controller", "ssnmpc", "--seeds", "2", "--executor", "ray", *FAST,
                f"paths.runs_dir={tmp_path}")
    assert r.returncode == 0, r.stderr
    (ray_folder,) = (tmp_path / "eval").iterdir()
    timing = ["solve_ms_mean", "solve_ms_p99"]
    local, remote = (pd.read_csv(f / "runs.csv").drop(columns=timing) for f in (folder, ray_folder))
    keys = ["controller", "seed"]
    pd.testing.assert_frame_equal(local.sort_values(keys).reset_index(drop=True), remote.sort_values(keys).reset_index(drop=True))


def test_agents_select_pairs_each_kept_policy_against_the_shipped_agent(tmp_path):
    """A training's kept policies judged by ``agents select``: one of them is the shipped both agent itself,
    which, paired against it on the same seeds, differs by exactly nothing; every candidate gets its own row."""
    import shutil

    from asnmpc.experiments.agents import AGENTS_DIR

    run = tmp_path / "run"
    (run / "evaluated").mkdir(parents=True)
    shutil.copy(AGENTS_DIR / "both" / "config.yaml", run / "config.yaml")
    shutil.copy(AGENTS_DIR / "both" / "layout.json", run / "evaluated" / "layout.json")
    shutil.copy(AGENTS_DIR / "both" / "policy.zip", run / "evaluated" / "0.zip")
    shutil.copy(AGENTS_DIR / "both-robust" / "policy.zip", run / "evaluated" / "4096.zip")
    r = run_cli("agents", "select", str(run), "--scenario", "inaccurate", "--seeds", "2", "--track", "oval", "--workers", "2",
                *FAST, f"paths.runs_dir={tmp_path / 'runs'}")
    assert r.returncode == 0, r.stderr
    (folder,) = (tmp_path / "runs" / "select").iterdir()
    ranked = pd.read_csv(folder / "select.csv").set_index("step")
    assert sorted(ranked.index) == [0, 4096]
    assert ranked.loc[0, "inaccurate_return_diff"] == 0.0 and ranked.loc[0, "inaccurate_gain_pct"] == 0.0
    assert ranked.loc[0, "policy"] == str(run / "evaluated" / "0.zip")
    runs = pd.read_csv(folder / "runs.csv")
    assert sorted(set(runs.controller)) == ["asnmpc", "step-0", "step-4096"] and set(runs.seed) == {100, 101}
    assert "best by the mean return difference" in r.stdout
    first = int(ranked.index[0])  # the printed ship command names the step ranked first
    assert f"--step {first}" in " ".join(r.stdout.split())


def test_a_selection_against_another_reference_runs_its_candidates_as_the_agent():
    """With ``--reference`` a static pair, the reference's jobs run that controller and every candidate the
    adaptive SNMPC with its own policy; the ranking leaves the reference out and orders the candidates by their
    return paired by seed against it (differences worked out by hand)."""
    from pathlib import Path

    from asnmpc.experiments.select import AGENT_CONTROLLER, rank, selection_jobs

    kept = {0: Path("evaluated/0.zip"), 4096: Path("evaluated/4096.zip")}
    jobs = selection_jobs(kept, ["accurate"], "oval", [1, 2], reference="ssnmpc-k0-n5")
    assert [(j.controller, j.name, j.policy) for j in jobs if j.seed == 1] == [
        ("ssnmpc-k0-n5", "ssnmpc-k0-n5", None), (AGENT_CONTROLLER, "step-0", "evaluated/0.zip"),
        (AGENT_CONTROLLER, "step-4096", "evaluated/4096.zip")]
    returns = {"ssnmpc-k0-n5": [10.0, 20.0], "step-0": [9.0, 19.0], "step-4096": [13.0, 21.0]}
    runs = pd.DataFrame([run_row(c, "accurate", s, 1.0, track="oval", episode_return=r)
                         for c, rs in returns.items() for s, r in zip((1, 2), rs)])
    ranked = rank(summarize(runs, reference="ssnmpc-k0-n5"), "ssnmpc-k0-n5")
    assert ranked.step.tolist() == [4096, 0]
    assert ranked.mean_return_diff.tolist() == pytest.approx([2.0, -1.0])  # (3 + 1) / 2 and (-1 - 1) / 2
