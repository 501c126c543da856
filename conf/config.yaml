# Top-level config: each group has a folder beside this file. Override on the command line:
#   asnmpc simulate --track modena disturbance=paper sim.duration_s=30
defaults:
  - asnmpc_schema   # the structured schema (asnmpc/experiments/config.py): types and known keys
  - track: monteblanco
  - vehicle: edgar
  - disturbance: none
  - sim: paper
  - estimator: none   # or innovation: the online noise estimate (conf/estimator)
  - controller: baseline
  - adapt: both
  - ppo: default
  - algo: ppo   # or dagger: imitate the oracle (conf/algo)
  - kappa_schedule: none   # or a hand placement of kappa along the track (conf/kappa_schedule)
  - scenario: null   # a named noise + assumption pair (conf/scenario), e.g. scenario=inaccurate
  - _self_

seed: 0
tag: ""
paths:
  runs_dir: ""     # default: runs/ in the repository
  tracks_dir: ""   # default: $ASNMPC_HOME/tracks or ~/.local/share/asnmpc/tracks
  cache_dir: ""    # default: $ASNMPC_CACHE or ~/.cache/asnmpc
