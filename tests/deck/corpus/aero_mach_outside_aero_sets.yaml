# bad input: aero_mach 0.5 where the model has aero data only at Mach 0
# expect: {file}:5, key 'flight': case 'M0.353-A0.500-V116.1-h3000/dH10.0-U+1.00': model 'typical-section': no aero set at Mach 0.5 (tolerance 0.01); tabulated: 0 (flight.aero_mach 0.5)
format: gustloads-deck/1
model: builtin:typical-section
flight:
  altitude_m: 3000
  eas_mps: 100.0
  aero_mach: 0.5
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
