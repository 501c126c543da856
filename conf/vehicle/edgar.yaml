# EDGAR research van (VW T7 Multivan), SI units. Tyres: Pacejka B, C, D (N), E.
name: edgar
m: 2520.0
I_z: 13600.0
l_f: 1.484
l_r: 1.644
rho: 1.225
S: 2.9
c_d: 0.35
g: 9.81
length: 4.973
width: 1.941
tyre_front: {B: 10.0, C: 1.3, D: 15591.427, E: 0.97}
tyre_rear: {B: 10.0, C: 1.6, D: 24629.523, E: 0.97}
delta_max: 0.61
omega_max: 0.322
jerk_min: -8.0
jerk_max: 6.0
v_lon_guard: 1.0
# Velocity-dependent acceleration limits (ggv): low up to v_switch_mps, high from v_switch_high_mps, linear between.
ggv:
  v_switch_mps: 11.11
  v_switch_high_mps: 12.0
  ax_max_low_mps2: 3.0
  ax_max_high_mps2: 2.5
  ax_min_low_mps2: -4.5
  ax_min_high_mps2: -3.5
  ay_max_mps2: 5.886
