"""A converged reference: the same Gauss-Newton SQP iterated until the step vanishes (for tests)."""

from __future__ import annotations

import numpy as np

from asnmpc.control.solver.rti import RtiResult, StructuredRti


def solve_converged(rti: StructuredRti, x0: np.ndarray, ref_x, ref_y, ref_yaw, ref_v, U0: np.ndarray, kappa: float, n_u: int,
                    sigma: np.ndarray, tol: float = 1e-7, max_iter: int = 200) -> tuple[RtiResult, int]:
    """Iterate full GN-SQP steps from ``U0`` until max |dU| < ``tol``; returns the last result and the count.

    Raises RuntimeError when it does not converge within ``max_iter``.
    """
    U = np.asarray(U0, dtype=float)
    for it in range(1, max_iter + 1):
        r = rti.step(x0, ref_x, ref_y, ref_yaw, ref_v, U, kappa, n_u, sigma)
        if r.status in ("nan", "qp_failure"):
            raise RuntimeError(f"reference solve failed at iteration {it}: {r.status}")
        step = float(np.max(np.abs(r.U - U)))
        U = r.U
        if step < tol:
            return r, it
    raise RuntimeError(f"GN-SQP did not converge in {max_iter} iterations (last step {step:.2e})")
