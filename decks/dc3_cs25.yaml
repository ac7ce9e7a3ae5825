# CS-25.341 gust loads of the Loads Kernel DC3 tutorial aircraft (examples/dc3, mass case M3),
# at the tutorial's flight point: ISA sea level, 70 m/s TAS, aero set Mach 0.27.
# The model is built from the finite-element and panel files (docs/own-aircraft.md):
#   make dc3        (= gustloads model build-fe examples/dc3/dc3.yaml -o build/dc3.h5)
# The tutorial's 10 gradients H = 9 ... 107 m (jcl_dc3_gust.py), up and down, U_ds of
# CS-25.341(a) with F_g from the JCL's weights and Z_mo; one von Karman case (L = 2500 ft,
# U_sigma of CS-25.341(b)).
format: gustloads-deck/1
name: dc3-cs25
model: ../build/dc3.h5
cs25:
  mtow_kg: 11883.98
  mlw_kg: 11793.40
  mzfw_kg: 10594.47
  zmo_ft: 26400.0            # the JCL's Z_mo = 8046.72 m
  speed: vc
flight:
  altitude_m: 0.0
  tas_mps: 70.0
  aero_mach: 0.27
  aero_mach_tolerance: 0.07   # the tutorial's own choice: Mach 0.27 tables at flight Mach 0.206
gusts:
  - kind: discrete
    gradient_m: [9.0, 16.0, 23.0, 30.0, 37.0, 51.0, 65.0, 79.0, 93.0, 107.0]
    amplitude: cs25
    direction: both
  - kind: continuous
    spectrum: von-karman
    scale_ft: 2500.0
    sigma: cs25
