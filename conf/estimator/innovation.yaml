# The online estimate of the state-estimation noise from the innovations (asnmpc/sim/sigma_estimator.py):
# a window of the last 4 s, no estimate in a run's first 1 s. With controller.sigma_assumption=estimated
# the SNMPC assumes it (before it is ready: controller.mpc.sigma_w).
name: innovation
window_s: 4.0
warmup_s: 1.0
# The model's one-step error per state (SI units) on noise-free runs of the loop, subtracted from the
# innovations' variance: 0 for a plant that is the model (asnmpc bench --estimator measures it; set it
# for a model mismatch such as sim.plant.m=2700).
model_error_std: {}
