# CS-25.341 lateral gusts on the built-in GTA at 200 kn EAS, sea level: the discrete gusts
# (a) of 10 gradients from 30 to 350 ft, both directions, and the continuous turbulence (b),
# von Karman with L = 2500 ft for the lateral component too, each along the lateral axis
# (gust velocity along +y). Open loop and the fin-damper law (rudder, include/gta_controls.yaml).
# The lateral gusts excite the antisymmetric half of the model alone (the symmetric modes
# stay at rest); the fin-root loads are the README table.
format: gustloads-deck/1
name: gta-lateral
include: include/gta_controls.yaml
model: builtin:gta
cs25:
  mtow_kg: 7500.0
  mlw_kg: 7000.0
  mzfw_kg: 6200.0
  zmo_ft: 35000.0
  speed: vc
control: [open-loop, fin-damper]
flight:
  altitude_ft: 0
  eas_kt: 200
  aero_mach: 0.3
  mach_tolerance: 0.01
gusts:
  - kind: discrete
    gradient_ft: cs25
    n_gradients: 10
    amplitude: cs25
    direction: both
    axis: lateral
    x0_m: 6.9
  - kind: continuous
    spectrum: von-karman
    scale_ft: 2500.0
    sigma: cs25
    axis: lateral
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 1500}
