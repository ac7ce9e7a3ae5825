# The seed's continuous case on the built-in GTA: Dryden turbulence, sigma = 100 ft/s,
# L = 2500 ft, V = 200 kn at sea level, open loop and with the Eq. (48) controller.
format: gustloads-deck/1
name: gta-continuous
include: include/gta_controls.yaml
model: builtin:gta
flight:
  altitude_m: 0.0
  tas_kt: 200.0
  aero_mach: 0.3
control: [open-loop, eq48]
gusts:
  - kind: continuous
    spectrum: dryden
    sigma_fps: 100.0
    scale_ft: 2500.0
solver:
  extrapolation: hold
  psd_grid: {kind: log, fmin_hz: 0.001, fmax_hz: 50.0, n: 3000}
