# The seed's discrete case on the built-in GTA: a 1-cos gust of 100 ft/s peak with
# f = 11 Hz (H = V/(2f)) at x0 = 6.9 m (wing leading edge), V = 200 kn at sea level,
# frequencies 0-50 Hz, open loop and with the Eq. (48) controller.
# The seed's window, -0.5 to 1.0 s, is too short for this lightly damped model: gustloads
# warns about wrap-around there, so the window here is -0.5 to 4.5 s.
format: gustloads-deck/1
name: gta-discrete
include: include/gta_controls.yaml
model: builtin:gta
flight:
  altitude_m: 0.0
  tas_kt: 200.0
  aero_mach: 0.3
control: [open-loop, eq48]
gusts:
  - kind: discrete
    gradient_m: 4.6768      # H = V / (2 f) = 102.89 / 22
    amplitude_fps: 100.0
    x0_m: 6.9
solver:
  fmax_hz: 50.0             # the table ends at k = 3 (42.7 Hz at 200 kn): hold above it
  extrapolation: hold
  t_before_s: 0.5
  time_window_s: 5.0
