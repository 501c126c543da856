"""The controller names of ``eval`` and ``ablate``: their config overrides and shipped agents.

Plain data with no imports, so that the CLI's help texts are built from it without loading the
experiment modules.
"""

from __future__ import annotations

# name -> (config overrides, shipped agent or None)
CONTROLLERS: dict[str, tuple[list[str], str | None]] = {
    "nmpc": (["controller=nmpc"], None),
    "ssnmpc": (["controller=snmpc", "adapt=none"], None),
    "asnmpc": (["controller=snmpc"], "both"),
    "asnmpc-kappa": (["controller=snmpc"], "kappa"),
    "asnmpc-uph": (["controller=snmpc"], "uph"),
    # The SNMPC assuming the online noise estimate (the scenario's sigma_w until it is ready), static and adaptive.
    "ssnmpc-est": (["controller=snmpc", "adapt=none", "estimator=innovation", "controller.sigma_assumption=estimated"], None),
    "asnmpc-est": (["controller=snmpc", "estimator=innovation", "controller.sigma_assumption=estimated"], "both"),
    # The agent trained under wrong assumptions (rl.assumption_factor).
    "asnmpc-robust": (["controller=snmpc"], "both-robust"),
    # The agent trained on random layouts (rl.tracks=[random]).
    "asnmpc-tracks": (["controller=snmpc"], "both-tracks"),
    # The ceiling of adaptation: each interval's best (kappa, n_u) of a grid, tried from the loop's state (``oracle.*``).
    "asnmpc-oracle": (["controller=snmpc", "adapt=both"], None),
}
ORACLE = "asnmpc-oracle"
# The oracle with its noise and objective in the name, e.g. asnmpc-oracle-sampled-reward (``jobs.parse_oracle``)
ORACLE_PATTERN = "asnmpc-oracle-<clairvoyant|sampled>-<reward|e_lat>"
STATIC_PATTERN = "ssnmpc-k<kappa>-n<n_u>"  # a static SNMPC with its own kappa and n_u (``jobs.parse_static``)
# An SNMPC controller with kappa placed by hand on stretches of the track (conf/kappa_schedule), e.g.
# asnmpc+monteblanco-synth-exits or asnmpc+monteblanco-synth-exits@0.8 (``jobs.split_scheduled``)
SCHEDULED_PATTERN = "<controller>+<kappa schedule>[@<kappa>]"
ABLATION_DEFAULTS = ["ssnmpc", "asnmpc", "asnmpc-kappa", "asnmpc-uph", "ssnmpc-est", "asnmpc-est", "asnmpc-robust", "asnmpc-tracks"]
