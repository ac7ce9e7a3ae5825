# bad input: aero_mach_tolerance accepts a difference to an aero_mach the deck never sets
# expect: {file}:8, key 'flight.aero_mach_tolerance': aero_mach_tolerance accepts a flight Mach away from aero_mach, but the flight section sets no aero_mach
format: gustloads-deck/1
model: builtin:typical-section
flight:
  altitude_m: 3000.0
  eas_mps: 100.0
  aero_mach_tolerance: 0.4
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
