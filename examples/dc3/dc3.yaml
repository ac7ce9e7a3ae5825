# build-fe spec of the DLR Loads Kernel DC3 tutorial model (files: BSD-3-Clause, LICENSE here).
# gustloads model build-fe examples/dc3/dc3.yaml -o dc3.h5     (docs/own-aircraft.md)
format: gustloads-fe-spec/1
name: dc3
description: >-
  DC-3 of the DLR Loads Kernel tutorial (doc/tutorials/DC3_model), mass case M3.
reference_length: 1.754          # m: c_ref / 2 (c_ref = 3.508 m, the JCL's), Nastran's k
gust_reference_x: 6.89           # m: wing root leading edge (CAERO1 6401001)
structure:
  bdf: fem/structure_only.bdf    # GRID, CORD2R, RBE2 (CBAR, PBAR, MAT1, CONM2 are in the matrices)
  mass_cases:                    # Nastran SOL103 HDF5 matrix exports: KGG, MGG, GM
    M3: fem/SOL103_M3.mtx.h5
    structure_only: fem/SOL103_structure_only.mtx.h5
  mass_case: M3
  uset: fem/uset.op2             # checked against the RBE2 m-set
modes:
  free_free: true
  rigid: [heave, pitch]          # of the six rigid-body motions about the CG
  n_elastic: 20                  # Loads Kernel's modes 7-26 of the gust JCL
  damping_ratio: 0.02            # the JCL's modal damping
  # Loads Kernel's own modal analysis of these matrices (tutorial gust_time_domain output)
  reference_hz: [3.13716140, 4.68251648, 7.20798842, 7.88159198, 8.33703334, 8.49130434,
                 9.88499185, 12.5695152, 15.3520000, 17.0224904, 17.1353125, 18.4415883,
                 25.3323405, 25.3529787, 26.8433851, 28.1886245, 32.0724571, 32.4562324,
                 35.1081211, 35.2877859]
  reference_rtol: 1.0e-6
aero:
  bdf: [aero/vt/vt.CAERO1, aero/left-ht/left-ht.CAERO1, aero/right-ht/right-ht.CAERO1,
        aero/left-wing/left-wing.CAERO1, aero/right-wing/right-wing.CAERO1,
        aero/vt/vt.AESURF, aero/left-ht/left-ht.AESURF, aero/right-ht/right-ht.AESURF,
        aero/left-wing/left-wing.AESURF, aero/right-wing/right-wing.AESURF,
        aero/vt/vt.AELIST, aero/left-ht/left-ht.AELIST, aero/right-ht/right-ht.AELIST,
        aero/left-wing/left-wing.AELIST, aero/right-wing/right-wing.AELIST]
  mach: [0.27]                   # the JCL's aero key VC
  k: [0.0, 0.05, 0.1, 0.2, 0.3, 0.45, 0.6, 0.8, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0]  # 6: 38 Hz at 70 m/s
  controls: none                 # AESURF surfaces not needed for open-loop gusts
splines:
  bdf: fem/sets_for_splines.bdf  # SET1 per component; no SPLINE cards in the tutorial
  list:
    - {kind: ips, caero: [3321001, 3322001], set: 332}                    # vt
    - {kind: ips, caero: [3331001, 3332001, 3333001], set: 333}           # left ht
    - {kind: ips, caero: [3341001, 3342001, 3343001], set: 334}           # right ht
    - {kind: ips, caero: [5401001, 5402001, 5403001, 5404001], set: 540}  # left wing
    - {kind: ips, caero: [6401001, 6402001, 6403001, 6404001], set: 640}  # right wing
monitors:
  bdf: fem/export_monitoring-stations.csv   # MONPNT1 + AECOMP (SET1 of outboard grids)
  stations: [WR01, WR03, WR05, WR07, WR09, WR11, WR13, WR15, WR17, WR19, WR21, WR23, WR25,
             WR27, WR29, WR31, WL01]
  components: [Fz, Mx, My]
  extra:                          # fuselage cuts: everything aft of / ahead of the cut
    - name: FUS_AFT
      point: [12.0, 0.0, 1.55]
      grids: {x_min: 12.0}        # aft fuselage, fin and tailplane
      boxes: {x_min: 12.0}
    - name: FUS_FWD
      point: [6.0, 0.0, 1.55]
      grids: {x_max: 6.0, of: [100001, 100002, 100003, 100004, 100005, 100006, 100007,
                               100008, 100009, 100010, 100011]}
      boxes: {x_max: 6.0}
accelerations:
  - {name: acc_cg, grid: 100004, component: z}
  - {name: acc_wingtip_r, grid: 64090031, component: z}
