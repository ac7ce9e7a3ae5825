"""Models from finite-element files (``gustloads model build-fe``).

:mod:`~gustloads.fe.bdf` reads Nastran bulk data, :mod:`~gustloads.fe.structure`
the matrices and DOF sets, :mod:`~gustloads.fe.modes` computes normal modes,
:mod:`~gustloads.fe.lattice` builds the doublet-lattice boxes (panelaero),
:mod:`~gustloads.fe.splines` couples boxes and structure, :mod:`~gustloads.fe.loads`
defines the monitor stations, :mod:`~gustloads.fe.spec` reads the spec file and
:mod:`~gustloads.fe.build` puts them together.
"""
