# The larger ranges of the paper's feasibility study, with the accurate assumption.
name: feasibility
disturbance: feasibility
sigma_assumption: accurate
sigma_w: null
