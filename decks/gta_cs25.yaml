# A certification-style CS-25.341 sweep of the built-in GTA: 10,647 cases.
#
# 3 control laws x 8 altitudes x 5 speeds x (45 gradients x up/down + 1 continuous),
# less the highest speed at the highest altitude (exclude). Gust velocities follow
# CS-25.341(a) (U_ds = U_ref F_g (H/350)^(1/6), at V_C) and 341(b) (U_sigma F_g, von Karman
# L = 2500 ft), with F_g from the weights below. The model carries one aero set at Mach
# 0.3; aero_mach applies it at every flight point (an engineering approximation this deck
# makes on purpose: add aero sets to the model for compressible points).
# The 1-g loads below are illustrative wing-root values for level flight (outboard lift
# less outboard weight); add_1g makes limit_max/limit_min total loads.
format: gustloads-deck/1
name: gta-cs25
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
control_laws:
  eq48-half:
    actuators:
      - surfaces: [aileron]
        num: [1984401.7075]
        den: [1.0, 376.99111843, 47374.1011, 1984401.7075]
    sensors: [wingtip_acc]
    controller:
      transfer_function:
        num: [-0.15, -1.5, -6000.0]
        den: [1.0, 300.0, 60000.0, 4000000.0]
control: [open-loop, eq48, eq48-half]
flight:
  altitude_ft: [0, 5000, 10000, 15000, 20000, 25000, 30000, 35000]
  eas_kt: [150, 175, 200, 225, 250]
  aero_mach: 0.3
  mach_tolerance: 0.01
  aero_mach_tolerance: 0.41   # flight Mach 0.23-0.70 accepted on the Mach 0.3 tables (above)
exclude:
  - {altitude_ft: 35000, eas_mps: {min: 125.0}}
gusts:
  - kind: discrete
    gradient_ft: cs25
    n_gradients: 45
    amplitude: cs25
    direction: both
    x0_m: 6.9
  - kind: continuous
    spectrum: von-karman
    scale_ft: 2500.0
    sigma: cs25
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 1500}
