# bad input: Mach 0.8 where the model has aero data only at Mach 0
# expect: {file}:5, key 'flight': case 'M0.800-V100.0-rho1.2250/dH10.0-U+1.00': model 'typical-section': no aero set at Mach 0.8 (tolerance 0.01); tabulated: 0; flight.aero_mach: M runs the tables of Mach M at this flight point (an approximation, warned per case unless flight.aero_mach_tolerance accepts it)
format: gustloads-deck/1
model: builtin:typical-section
flight:
  mach: [0.0, 0.8]
  tas_mps: 100.0
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: 10.0
    amplitude_mps: 1.0
