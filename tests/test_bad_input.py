"""Bad input, one case per mistake a user can make: one ``error: ...`` line, exit code 2, no traceback,
nothing written. The command line runs in-process (``asnmpc.cli.main``), as the entry point does."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest

from asnmpc import cli

def _files(tmp_path):
    """Malformed inputs on disk: track files, a policy folder without layout, an empty folder."""
    (tmp_path / "bad.yaml").write_text("name: bad\nlayout: {segments: [{straight: 100}]}\n")
    (tmp_path / "broken.yaml").write_text("name: [unclosed\n")
    ring = [(50 * np.cos(a), 50 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 60, endpoint=False)]
    (tmp_path / "neg.csv").write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "".join(f"{x},{y},-1,2\n" for x, y in ring))
    (tmp_path / "keys.json").write_text(json.dumps({"X": [0, 1, 2]}))
    (tmp_path / "nolayout").mkdir()
    (tmp_path / "nolayout" / "policy.zip").write_bytes(b"zip")
    (tmp_path / "empty").mkdir()
    (tmp_path / "mismatch").mkdir()
    (tmp_path / "mismatch" / "policy.zip").write_bytes(b"zip")
    (tmp_path / "mismatch" / "layout.json").write_text(json.dumps({"action": {"mode": "kappa", "nvec": [21]}, "observation": [], "n_p": 38, "ref_stride": 2}))
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "plan.json").write_text(json.dumps({"command": "eval"}))


CASES = [
    # tracks
    (["simulate", "--track", "nowhere"], "unknown track 'nowhere'"),
    (["simulate", "--track", "{tmp}/bad.yaml"], "bad"),
    (["simulate", "--track", "{tmp}/broken.yaml"], "broken.yaml"),
    (["simulate", "--track", "{tmp}/neg.csv"], "negative width"),
    (["tracks", "import", "{tmp}/keys.json", "--name", "k"], "keys.json"),
    (["tracks", "import", "/nonexistent/track.json", "--name", "x"], "not found"),
    # configs
    (["simulate", "sim.nosuchkey=1"], "sim.nosuchkey"),
    (["simulate", "sim.duration_s=abc"], "could not be converted"),
    (["simulate", "sim.duration_s=-5"], "sim.duration_s"),
    (["simulate", "sim.dt=0"], "sim.dt"),
    (["simulate", "--disturbance", "storm"], "storm"),
    (["simulate", "sim=fast"], "fast"),
    (["simulate", "--scenario", "windy"], "windy"),
    (["simulate", "sim.actuation=torque"], "sim.actuation"),
    (["simulate", "sim.reference=spline"], "sim.reference"),
    (["simulate", "sim.reference_from=gps"], "sim.reference_from"),
    (["simulate", "sim.estimate_window.psi=0"], "sim.estimate_window.psi"),
    (["simulate", "+sim.estimate_window.speed=2"], "unknown states"),
    (["simulate", "+sim.plant.mass=3"], "sim.plant"),
    (["simulate", "track.lateral_scale=1.5"], "track.lateral_scale"),
    # sigmas
    (["simulate", "--disturbance", "paper", "disturbance.sigma.v_lon=[-1,0.5]"], "below zero"),
    (["simulate", "--disturbance", "paper", "disturbance.sigma.v_lon=[1.0,0.5]"], "reversed"),
    (["simulate", "--disturbance", "paper", "disturbance.period_s=0"], "disturbance.period_s"),
    (["simulate", "--disturbance", "paper", "+disturbance.sigma.wind=[0,1]"], "unknown sigma keys"),
    (["simulate", "--controller", "snmpc", "controller.mpc.sigma_w=[0.1,-1,0]"], "sigma_w"),
    # kappa and n_u
    (["simulate", "--controller", "snmpc", "controller.mpc.kappa=-1"], "kappa"),
    (["simulate", "--controller", "snmpc", "controller.mpc.infeasible_from_node=0"], "infeasible_from_node"),
    (["simulate", "--controller", "snmpc", "controller.mpc.n_u=40"], "n_u"),
    (["simulate", "--controller", "snmpc", "controller.sigma_assumption=magic"], "sigma_assumption"),
    (["simulate", "--controller", "snmpc", "controller.mpc.pce_points=sobol"], "pce_points"),
    (["simulate", "--controller", "nmpc", "controller.mpc.kappa=0.3"], "cannot take effect"),
    (["bench", "controller.mpc.n_u=10"], "cannot take effect"),
    (["train", "adapt.mode=all"], "adapt.mode"),
    # seeds
    (["eval", "--seeds", "0"], "--seeds"),
    (["simulate", "seed=abc"], "seed"),
    (["ablate", "--study", "static-grid", "--grid-seeds", "0"], "--grid-seeds"),
    # policy files
    (["eval", "--controller", "asnmpc", "--policy", "/nonexistent/policy.zip"], "not found"),
    (["eval", "--controller", "asnmpc", "--policy", "{tmp}/nolayout/policy.zip"], "layout.json"),
    (["eval", "--controller", "asnmpc", "--policy", "{tmp}/mismatch/policy.zip"], "layout mismatch"),
    # run folders for --resume
    (["ablate", "--resume", "{tmp}/nowhere"], "does not exist"),
    (["ablate", "--resume", "{tmp}/empty"], "plan.json"),
    (["ablate", "--resume", "{tmp}/other"], "not of asnmpc ablate"),
    (["eval", "--resume", "{tmp}/empty"], "plan.json"),
    (["train", "--resume", "{tmp}/empty"], "not a training run folder"),
    (["agents", "ship", "{tmp}/empty", "--name", "x"], "not a training run folder to ship"),
    (["agents", "status", "{tmp}/empty"], "no eval.csv"),
    (["agents", "status", "asnmpc/agents/both", "--window", "1"], "--window: expected a fraction"),
    (["agents", "select", "{tmp}"], "expected a training run with ppo.keep_evaluated=true"),
    (["agents", "select", "{tmp}", "--seeds", "0"], "--seeds: expected at least 1"),
    # CLI options
    (["bench", "--calls", "0"], "--calls"),
    (["train", "--n-envs", "0"], "--n-envs"),
    (["train", "ppo.n_steps=0"], "ppo.n_steps"),
    (["train", "ppo.eval_score=median"], "ppo.eval_score"),
    (["train", "ppo.init_policy=nosuch"], "ppo.init_policy=nosuch: no such agent or policy file"),
    (["train", "ppo.eval_scenarios=[inaccurate,nosuch]"], "ppo.eval_scenarios: unknown scenario 'nosuch'"),
    (["train", "ppo.eval_violation_penalty_m=-0.1"], "ppo.eval_violation_penalty_m: expected >= 0 (m)"),
    (["train", "--executor", "slurm"], "--executor slurm"),
    (["train", "--executor", "ray", "--n-envs", "512"], "Ray"),  # more workers than CPUs, or no Ray installed
    (["bench", "--executor", "ray"], "only the --rl rows"),
    (["simulate", "--controller", "snmpc", "controller.sigma_assumption=estimated"], "expected an estimator"),
    (["simulate", "estimator=innovation", "estimator.window_s=0.01"], "estimator.window_s"),
    (["simulate", "estimator=innovation", "+estimator.model_error_std.v_up=0.1"], "estimator.model_error_std"),
    (["simulate", "estimator.name=kalman"], "estimator.name"),
    (["train", "rl.assumption_factor=[2,0.5]"], "rl.assumption_factor"),
    (["train", "scenario=inaccurate", "rl.assumption_factor=[0.5,2]"], "controller.sigma_assumption=accurate"),
    (["train", "rl.assumption_scenarios=[nowhere]"], "rl.assumption_scenarios: unknown scenario 'nowhere'"),
    (["train", "rl.assumption_scenarios=[accurate]"], "scenario 'accurate' must fix the SNMPC's sigma_w"),
    (["train", "rl.assumption_scenarios=[inaccurate]", "rl.assumption_scenario_share=1.5"], "rl.assumption_scenario_share"),
    (["train", "estimator=innovation", "rl.choose_estimate=true"], "so it needs rl.observe_estimate=true"),
    (["train", "rl.assumption_redraw=always"], "rl.assumption_redraw"),
    (["train", "rl.reward_violated_mode=double"], "rl.reward_violated_mode"),
    (["bench", "--estimator", "--seeds", "0"], "--seeds"),
    (["bench", "--train", "--rollouts", "0"], "--rollouts and --n-envs: expected >= 1"),
    (["bench", "--oracle", "--intervals", "0"], "--intervals: expected >= 1"),
    (["bench", "--oracle", "oracle.n_u=[]"], "oracle.kappa, oracle.n_u: expected a grid"),
    (["simulate", "--controller", "snmpc", "controller.mpc.globalization=newton"], "controller.mpc.globalization: expected one of line-search, fixed-step"),
    (["eval", "--controller", "ssnmpc", "--seeds", "1", "controller.mpc.globalization=full"], "controller.mpc.globalization"),
    (["ablate", "--study", "everything"], "--study"),
    (["eval", "--executor", "dask", "--track", "oval", "--controller", "nmpc", "--seeds", "1", "sim.duration_s=0.1"], "executor"),
    (["eval", "--controller", "pid"], "unknown controller 'pid'"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.kappa=[]"], "oracle.kappa, oracle.n_u: expected a grid of at least one value each"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.kappa=[0.4,2.5]"], "oracle.kappa: expected values in [0, 2] on the agent's 0.1 grid, got [2.5]"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.kappa=[0.42]"], "oracle.kappa: expected values in [0, 2] on the agent's 0.1 grid"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.n_u=[0,50]"], "oracle.n_u: expected whole numbers of nodes in [1, 38], got [0, 50]"),
    (["eval", "--controller", "asnmpc-oracle-sampled-reward", "oracle.draws=0"], "oracle.draws: expected >= 1, got 0"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.lookahead=0"], "oracle.lookahead: expected >= 1"),
    (["eval", "--controller", "asnmpc-oracle", "oracle.noise=psychic"], "oracle.noise: expected one of clairvoyant, sampled"),
    (["eval", "--controller", "asnmpc-oracle", "controller.mpc.n_samples=0"], "asnmpc-oracle: expected the SNMPC with PCE samples"),
    (["eval", "--controller", "asnmpc-oracle-sampled-median"], "unknown controller 'asnmpc-oracle-sampled-median'"),
    (["eval", "--controller", "ssnmpc", "--reference", "asnmpc"], "--reference asnmpc: expected one of the controllers"),
    (["eval", "--scenario", "stormy"], "unknown scenario 'stormy'"),
    (["hotspots", "{tmp}/empty"], "no finished jobs"),
    (["eval", "--controller", "asnmpc+nowhere"], "expected an SNMPC controller+kappa schedule"),
    (["eval", "--controller", "nmpc+monteblanco-synth-exits"], "expected an SNMPC controller+kappa schedule"),
    (["eval", "--controller", "asnmpc+monteblanco-synth-exits@high"], "expected a number after @, got 'high'"),
    (["eval", "--controller", "asnmpc+monteblanco-synth-exits", "--track", "modena"], "placed on track 'monteblanco-synth', but the run is on 'modena'"),
    (["train", "--track", "monteblanco-synth", "kappa_schedule=monteblanco-synth-exits", "rl.kappa_schedule.kappa=5"], "rl.kappa_schedule.kappa: expected a kappa in [0, 2]"),
    (["train", "--track", "monteblanco-synth", "kappa_schedule=monteblanco-synth-exits", "rl.kappa_schedule.spans=[[40,20]]"], "rl.kappa_schedule.spans"),
    (["hotspots", "{tmp}/nowhere", "--bin-m", "0"], "--bin-m: expected a bin length > 0 m"),
    (["front", "{tmp}/empty"], "no finished jobs"),
]


@pytest.mark.parametrize("args, needle", CASES, ids=[" ".join(a) for a, _ in CASES])
def test_bad_input_is_one_error_line(tmp_path, monkeypatch, capsys, args, needle):
    _files(tmp_path)
    runs = tmp_path / "runs"
    argv = [a.replace("{tmp}", str(tmp_path)) for a in args]
    if argv[0] not in ("tracks", "agents", "hotspots", "front"):
        argv.append(f"paths.runs_dir={runs}")
    monkeypatch.setattr(sys, "argv", ["asnmpc", *argv])
    with pytest.raises(SystemExit) as exit_:
        cli.main()
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert exit_.value.code == 2, err
    assert len(lines) == 1 and lines[0].startswith("error: ") and needle in lines[0], err
    assert "Traceback" not in err
    assert not runs.exists() or not any(p for p in runs.rglob("*") if p.is_file()), sorted(runs.rglob("*"))


def test_there_are_at_least_thirty_distinct_cases():
    assert len({tuple(a) for a, _ in CASES}) >= 30
