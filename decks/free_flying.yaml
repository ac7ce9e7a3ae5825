# A free-flying aircraft as FE codes export it (builtin:free-flying, issue 13): six
# rigid-body modes with round-off stiffness of both signs, spurious k = 0 entries in the
# rigid columns, 32 k from 0 to 8, wing-root loads on both sides. Every case solves ok
# with the default settings: the near-zero rigid-body roots are treated as at s = 0 and
# the rigid displacement outputs (cg_heave, yaw_angle) drift (NaN, named in a warning).
format: gustloads-deck/1
name: free-flying
model: builtin:free-flying
flight:
  mach: 0.2                 # the aero set's Mach
  tas_mps: 70.0
  density_kgm3: 1.225
gusts:
  - kind: discrete
    gradient_m: [9.0, 20.0, 40.0, 60.0, 80.0, 107.0, 30.0, 50.0]
    amplitude_mps: 1.0
  - kind: continuous
    spectrum: von-karman
    scale_m: 762.0
    sigma_mps: 1.0
