# Pure pursuit on steering + PI on speed, within the input limits.
name: baseline
sigma_assumption: fixed
