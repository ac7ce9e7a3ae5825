# The CS-25.341 sweep of gta_cs25.yaml along both gust axes, vertical and lateral.
#
# 3 control laws x 8 altitudes x 5 speeds x 2 axes x (45 gradients x up/down + 1
# continuous), less the highest speed at the highest altitude (exclude): 21,294 cases.
# CS-25.341(a) and (b) ask for each gust vertically and laterally; a lateral gust gets the
# same U_ds and U_sigma, and the lateral turbulence the same scale (2500 ft). The laws:
# open loop, eq48 (ailerons, wing-tip accelerometer) and fin-damper (rudder, fin-tip
# lateral accelerometer); each job is solved on the mode family its gust axis excites.
# Gust velocities follow CS-25.341(a) (U_ds = U_ref F_g (H/350)^(1/6), at V_C) and 341(b)
# (U_sigma F_g, von Karman L = 2500 ft), with F_g from the weights below. The model carries
# a symmetric and an antisymmetric aero set at Mach 0.3; aero_mach applies them at every
# flight point (an engineering approximation, as in gta_cs25.yaml).
# The 1-g loads below are illustrative wing-root values for level flight (outboard lift
# less outboard weight); add_1g makes limit_max/limit_min total loads.
format: gustloads-deck/1
name: gta-cs25-lateral
include: include/gta_controls.yaml
model: builtin:gta
cs25:
  mtow_kg: 7500.0
  mlw_kg: 7000.0
  mzfw_kg: 6200.0
  zmo_ft: 35000.0
  speed: vc
one_g:
  root_shear: 18000.0
  root_bending: 68000.0
add_1g: true
control: [open-loop, eq48, fin-damper]
flight:
  altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]
  eas_kt: [150, 175, 200, 225, 250]
  aero_mach: 0.3
  aero_mach_tolerance: 0.41   # flight Mach 0.23-0.70 accepted on the Mach 0.3 tables (above)
  mach_tolerance: 0.01
exclude:
  - {altitude_ft: 35000, eas_mps: {min: 125.0}}
gusts:
  - kind: discrete
    gradient_ft: cs25
    n_gradients: 45
    amplitude: cs25
    direction: both
    axis: [vertical, lateral]
    x0_m: 6.9
  - kind: continuous
    spectrum: von-karman
    scale_ft: 2500.0
    sigma: cs25
    axis: [vertical, lateral]
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 1500}
