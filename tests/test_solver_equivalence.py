"""The generated solver gives the controls of the numpy solver it replaced (``oracle_rti``), call by
call, on a recorded closed-loop run: the same states, reference windows, warm starts and QP
multipliers go to both, and every plan must agree to 1e-8."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from asnmpc.control.mpc import Mpc
from asnmpc.experiments.build import build_loop, solver_cache
from asnmpc.experiments.config import compose_config
from oracle_rti import NumpyRti

# (kappa, n_u) changed every 125 calls, so the run covers short, long and no UPH and kappa 0.
SCHEDULE = [(0.42, 25), (1.2, 5), (0.0, 38), (0.7, 1), (0.42, 0), (2.0, 12), (0.3, 30), (0.42, 25)]


@pytest.mark.parametrize("stochastic, calls", [(True, 1000), (False, 300)])
def test_generated_solver_reproduces_the_numpy_solver(stochastic, calls):
    cfg, _ = compose_config(["track.name=monteblanco", f"sim.duration_s={calls * 0.02}", "sim.start_s=900"])
    settings = dataclasses.replace(cfg.controller.mpc, dt_call=cfg.sim.dt)
    mpc = Mpc(cfg.vehicle, settings, solver_cache(cfg), stochastic=stochastic)
    oracle = NumpyRti(cfg.vehicle, dataclasses.replace(settings, cflags=["-O3"]), solver_cache(cfg), stochastic)
    assert mpc.rti.build["mode"] == "compiled" and mpc.rti.build["condense"] == "compiled"
    loop = build_loop(dataclasses.replace(cfg, controller=dataclasses.replace(cfg.controller, name="snmpc" if stochastic else "nmpc")), mpc)
    solve = mpc.solve
    seen = {"calls": 0, "max_du": 0.0, "statuses": set()}

    def both(x, ref, U):
        if stochastic:
            kappa, n_u = SCHEDULE[seen["calls"] // 125 % len(SCHEDULE)]
            mpc.set_params(kappa=kappa, n_u=n_u)
        oracle.qp.lam_hard, oracle.qp.lam_soft = mpc.rti.qp.lam_hard.copy(), mpc.rti.qp.lam_soft.copy()
        expected = oracle.step(x, ref.x, ref.y, ref.yaw, ref.v, U, mpc.kappa, mpc.n_u, mpc.sigma_w)
        got = solve(x, ref, U)
        assert got.status == expected.status
        seen["max_du"] = max(seen["max_du"], float(np.max(np.abs(got.U - expected.U))))
        assert np.max(np.abs(got.U - expected.U)) <= 1e-8, seen["calls"]
        assert got.cost == pytest.approx(expected.cost, rel=1e-9)
        seen["calls"] += 1
        seen["statuses"].add(got.status)
        return got

    mpc.solve = both
    result = loop.run()
    # Each step is one call, the first also 9 warm-up iterations from a zero plan.
    assert seen["calls"] == calls + mpc.first_iterations - 1 and result.summary["stop_reason"] == "duration"
