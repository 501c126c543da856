"""Action decoding and the observation layout of the look-ahead agent (paper Sec. IV)."""

from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from asnmpc.errors import check_choice

MODES = ("both", "kappa", "uph", "none")
# The MPC parameters (``controller.mpc.<name>``) each mode adapts; the others stay fixed.
ADAPTED = {"both": ("kappa", "n_u"), "kappa": ("kappa",), "uph": ("n_u",), "none": ()}
KAPPA_STEPS = 21  # kappa = 0.0, 0.1, ..., 2.0
KAPPA_MAX = 0.1 * (KAPPA_STEPS - 1)


@dataclass(frozen=True)
class ActionCodec:
    """Maps an action to (kappa, n_u) for one adaptation mode.

    both: MultiDiscrete([21, N_p]) -> kappa = 0.1 i, n_u = j + 1; kappa: Discrete(21) with n_u fixed;
    uph: Discrete(N_p) with kappa fixed; none: Discrete(1), both fixed (the static SNMPC). The fixed
    values are ``kappa`` and ``n_u`` (nodes). With ``choose_estimate`` a last dimension of 2 picks what the
    SNMPC assumes for sigma_w: 0 the assumption, 1 the online estimate (``estimate_chosen``).
    """

    mode: str
    n_p: int
    kappa: float
    n_u: int
    choose_estimate: bool = False

    def __post_init__(self) -> None:
        check_choice("adapt.mode", self.mode, MODES)

    @property
    def nvec(self) -> list[int]:
        """The size of each discrete dimension of the action."""
        base = {"both": [KAPPA_STEPS, self.n_p], "kappa": [KAPPA_STEPS], "uph": [self.n_p], "none": [1]}[self.mode]
        return base + [2] if self.choose_estimate else base

    @property
    def space(self) -> gym.Space:
        nvec = self.nvec
        return gym.spaces.Discrete(nvec[0]) if len(nvec) == 1 else gym.spaces.MultiDiscrete(nvec)

    def _indices(self, i_kappa: int, i_n_u: int) -> list[int]:
        """This mode's action, one index per dimension, from the kappa index (kappa = 0.1 i) and the n_u index
        (n_u - 1); with ``choose_estimate`` the last one chooses the assumption (0)."""
        base = {"both": [i_kappa, i_n_u], "kappa": [i_kappa], "uph": [i_n_u], "none": [0]}[self.mode]
        return base + [0] if self.choose_estimate else base

    def logit_offsets(self, size: float) -> np.ndarray:
        """Offsets for the policy's action logits (one block of logits per discrete dimension, concatenated,
        as SB3's categorical heads lay them out) that raise the fixed values' actions by ``size``: an
        untrained agent then picks kappa and n_u near ``kappa`` and ``n_u`` most often (kappa on the 0.1 grid)."""
        i_kappa = min(max(int(round(self.kappa / 0.1)), 0), KAPPA_STEPS - 1)
        i_n_u = min(max(self.n_u - 1, 0), self.n_p - 1)
        raised = self._indices(i_kappa, i_n_u)
        out = []
        for n, i in zip(self.nvec, raised, strict=True):
            b = np.zeros(n)
            b[i] = size
            out.append(b)
        return np.concatenate(out)

    def decode(self, action) -> tuple[float, int]:
        a = np.asarray(action).ravel()
        if self.mode == "both":
            return round(0.1 * int(a[0]), 10), int(a[1]) + 1
        if self.mode == "kappa":
            return round(0.1 * int(a[0]), 10), self.n_u
        if self.mode == "uph":
            return self.kappa, int(a[0]) + 1
        return self.kappa, self.n_u

    def encode(self, kappa: float, n_u: int) -> np.ndarray:
        """The action that ``decode`` maps to (``kappa``, ``n_u``): kappa on the 0.1 grid, n_u in nodes; a value this
        mode does not adapt must be its fixed one. With ``choose_estimate``, the assumption is chosen. A one-dimensional
        space's action is a 0-d array, as the policy predicts it."""
        wanted = {"kappa": kappa, "n_u": n_u}
        if any(wanted[name] != getattr(self, name) for name in wanted.keys() - set(ADAPTED[self.mode])):
            raise ValueError(f"adapt={self.mode} keeps kappa {self.kappa:g} and n_u {self.n_u}: no action gives ({kappa:g}, {n_u})")
        action = np.array(self._indices(int(round(kappa * 10)), int(n_u) - 1))
        return action.reshape(()) if len(action) == 1 else action

    def estimate_chosen(self, action) -> bool:
        """Whether ``action`` makes the SNMPC assume the online estimate (``choose_estimate``; else never)."""
        return self.choose_estimate and int(np.asarray(action).ravel()[-1]) == 1


# The online noise estimate (``rl.observe_estimate``), appended after the reference so that a policy without it
# keeps its inputs' places (``policy.widened_params``).
ESTIMATE_FIELDS = [("est_sigma_v_lon_mps", 1.5), ("est_sigma_v_lat_mps", 1.5), ("est_sigma_psi_dot_radps", 0.1)]


def observation_fields(n_ref: int, estimate: bool = False) -> list[tuple[str, float]]:
    """(name, scale) of each observation entry; the observation is value / scale (about unit size). With
    ``estimate``, the online estimate of sigma_w comes last."""
    fields = [
        ("v_lon_mps", 40.0), ("v_lat_mps", 5.0), ("psi_dot_radps", 1.0), ("delta_f_rad", 0.61), ("a_mps2", 5.0),
        ("last_max_abs_e_lat_m", 2.0), ("last_max_abs_e_v_mps", 5.0), ("last_infeasible", 1.0), ("last_violation", 1.0),
        ("sigma_v_lon_mps", 1.5), ("sigma_v_lat_mps", 1.5), ("sigma_psi_dot_radps", 0.1),
        ("kappa", 2.0), ("T_u_over_T_p", 1.0),
    ]
    for i in range(n_ref):
        fields += [(f"ref{i}_x_ego_m", 100.0), (f"ref{i}_y_ego_m", 100.0), (f"ref{i}_v_mps", 40.0)]
    return fields + (ESTIMATE_FIELDS if estimate else [])
