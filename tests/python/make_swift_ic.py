#!/usr/bin/env python3
"""Write initial conditions in the layout of SWIFT's Evrard makeIC.py
(examples/HydroTests/EvrardCollapse_3D/makeIC.py), from particles galmix dumped.

    python3 make_swift_ic.py PARTICLES.txt OUT.hdf5

PARTICLES.txt: `id x y z vx vy vz m u h rho` per gas particle (G = M = R = 1).

As that script does: the sphere moved to the centre of a box of side 100 R; Header
attributes as scalars and lists (BoxSize, NumPart_Total/_HighWord/_ThisFile, Time,
NumFilesPerSnapshot, MassTable, Flag_Entropy_ICs, Dimension); Units as scalars, all 1
(SWIFT's parameter file sets G = 1); PartType0 with GADGET's names: Coordinates (double),
Velocities, Masses, SmoothingLength, InternalEnergy, Density (float), ParticleIDs and
MaterialIDs (unsigned long).

Exit codes: 0 written, 2 usage, 3 h5py unavailable.
"""

import sys


def main(argv):
    if len(argv) != 3:
        print(f"usage: {argv[0]} PARTICLES.txt OUT.hdf5", file=sys.stderr)
        return 2
    try:
        import h5py
        import numpy as np
    except Exception as e:
        print(f"readers unavailable: {type(e).__name__}: {e}")
        return 3
    rows = np.loadtxt(argv[1], ndmin=2)
    ids = rows[:, 0].astype(np.uint64)
    pos, vel = rows[:, 1:4], rows[:, 4:7]
    m, u, h, rho = rows[:, 7], rows[:, 8], rows[:, 9], rows[:, 10]
    R = 1.0
    n = len(ids)
    pos = pos + np.array([50.0 * R, 50.0 * R, 50.0 * R])
    with h5py.File(argv[2], "w") as f:
        grp = f.create_group("/Header")
        grp.attrs["BoxSize"] = [100.0 * R, 100.0 * R, 100.0 * R]
        grp.attrs["NumPart_Total"] = [n, 0, 0, 0, 0, 0]
        grp.attrs["NumPart_Total_HighWord"] = [0, 0, 0, 0, 0, 0]
        grp.attrs["NumPart_ThisFile"] = [n, 0, 0, 0, 0, 0]
        grp.attrs["Time"] = 0.0
        grp.attrs["NumFilesPerSnapshot"] = 1
        grp.attrs["MassTable"] = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        grp.attrs["Flag_Entropy_ICs"] = 0
        grp.attrs["Dimension"] = 3
        grp = f.create_group("/Units")
        grp.attrs["Unit length in cgs (U_L)"] = 1.0
        grp.attrs["Unit mass in cgs (U_M)"] = 1.0
        grp.attrs["Unit time in cgs (U_t)"] = 1.0
        grp.attrs["Unit current in cgs (U_I)"] = 1.0
        grp.attrs["Unit temperature in cgs (U_T)"] = 1.0
        grp = f.create_group("/PartType0")
        grp.create_dataset("Coordinates", data=pos, dtype="d")
        grp.create_dataset("Velocities", data=vel, dtype="f")
        grp.create_dataset("Masses", data=m, dtype="f")
        grp.create_dataset("SmoothingLength", data=h, dtype="f")
        grp.create_dataset("InternalEnergy", data=u, dtype="f")
        grp.create_dataset("ParticleIDs", data=ids, dtype="L")
        grp.create_dataset("Density", data=rho, dtype="f")
        grp.create_dataset("MaterialIDs", data=np.zeros(n), dtype="L")
    print(f"wrote {n} particles in SWIFT's makeIC layout to {argv[2]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
