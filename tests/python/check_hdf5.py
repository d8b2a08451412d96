#!/usr/bin/env python3
"""Check that swiftsimio, yt and pynbody read a galmix HDF5 snapshot as the galmix TIPSY
snapshot of the same particles says.

    python3 check_hdf5.py SNAPSHOT.hdf5 SNAPSHOT.tipsy LENGTH_KPC MASS_MSUN

Both files were written by tests/hdf5_readers.rs from the same particles (every kind).
Per particle ID, each reader's positions (less Header/Shift), masses, IDs and gas
densities must equal TIPSY's within its f32 rounding (rtol 1e-6), read as the file's raw
numbers; and, through each reader's units, in kpc and M_sun against the run's units
(LENGTH_KPC, MASS_MSUN) within 1e-5 (swiftsimio rounds its base units to 5 figures).
yt must also make a density projection holding the gas mass.

Exit codes: 0 match, 1 mismatch, 2 usage, 3 a reader unavailable.
"""

import sys

RTOL_RAW = 1e-6
RTOL_UNITS = 1e-5


def main(argv):
    if len(argv) != 5:
        print(f"usage: {argv[0]} SNAPSHOT.hdf5 SNAPSHOT.tipsy LENGTH_KPC MASS_MSUN", file=sys.stderr)
        return 2
    h5, tipsy = argv[1], argv[2]
    length_kpc, mass_msun = float(argv[3]), float(argv[4])
    try:
        import warnings

        import h5py
        import numpy as np
        import pynbody
        import swiftsimio
        import unyt
        import yt
    except Exception as e:  # ImportError, or a broken install
        print(f"readers unavailable: {type(e).__name__}: {e}")
        return 3
    print(
        f"h5py {h5py.__version__}, swiftsimio {swiftsimio.__version__}, yt {yt.__version__}, "
        f"pynbody {pynbody.__version__}, numpy {np.__version__}"
    )
    yt.set_log_level(40)
    warnings.simplefilter("ignore")
    errors = []
    with h5py.File(h5, "r") as f:
        shift = np.asarray(f["Header"].attrs["Shift"], dtype=np.float64)
    want = tipsy_truth(pynbody, np, tipsy)
    units = dict(length_kpc=length_kpc, mass_msun=mass_msun)
    check_swiftsimio(swiftsimio, unyt, np, h5, want, shift, units, errors)
    check_yt(yt, np, h5, want, shift, units, errors)
    check_pynbody(pynbody, np, h5, want, shift, units, errors)
    if errors:
        print("MISMATCH between the readers and the galmix HDF5 writer:")
        for e in errors:
            print(f"  - {e}")
        return 1
    print(f"OK: swiftsimio, yt and pynbody agree with TIPSY on {len(want['id'])} particles")
    return 0


def tipsy_truth(pynbody, np, path):
    """id -> pos, mass, rho (rho NaN where TIPSY has none) from the TIPSY file, raw."""
    s = pynbody.load(path)
    raw = lambda a: np.asarray(a.view(np.ndarray), dtype=np.float64)
    ids = np.asarray(s["iord"], dtype=np.int64)
    rho = np.full(len(s), np.nan)
    gas = s.gas
    gas_index = {int(i): k for k, i in enumerate(np.asarray(gas["iord"]))}
    gas_rho = raw(gas["rho"])
    for k, i in enumerate(ids):
        if int(i) in gas_index:
            rho[k] = gas_rho[gas_index[int(i)]]
    return {"id": ids, "pos": raw(s["pos"]), "mass": raw(s["mass"]), "rho": rho}


def compare(errors, label, ids, got, want, key, rtol, np, scale=1.0):
    """got[key] (per `ids`) against TIPSY's values of the same IDs."""
    index = {int(i): k for k, i in enumerate(want["id"])}
    missing = [int(i) for i in ids if int(i) not in index]
    if missing:
        errors.append(f"{label}: IDs not in the TIPSY file, first {missing[0]}")
        return
    rows = np.array([index[int(i)] for i in ids], dtype=np.int64)
    w = want[key][rows] * scale
    g = np.asarray(got, dtype=np.float64)
    if g.shape != w.shape:
        errors.append(f"{label} {key}: shape {g.shape}, TIPSY {w.shape}")
        return
    atol = rtol * np.nanmax(np.abs(w)) if key == "pos" else 0.0
    bad = ~np.isclose(g, w, rtol=rtol, atol=atol)
    if bad.any():
        k = np.argwhere(bad)[0][0]
        errors.append(
            f"{label} {key}: {bad.sum()} values differ beyond rtol {rtol}; "
            f"first id {ids[k]}: {g[k]} vs TIPSY {w[k]}"
        )


def check_swiftsimio(sw, unyt, np, h5, want, shift, units, errors):
    data = sw.load(h5)
    code = data.metadata.code["Code"]
    code = code.decode() if hasattr(code, "decode") else code
    if code != "galmix":
        errors.append(f"swiftsimio: metadata.code['Code'] = {code!r}, not 'galmix'")
    L, M = units["length_kpc"], units["mass_msun"]
    length = data.metadata.units.length.to("kpc").value
    mass = data.metadata.units.mass.to("Msun").value
    if abs(length / L - 1) > RTOL_UNITS or abs(mass / M - 1) > RTOL_UNITS:
        errors.append(f"swiftsimio units: length {length} kpc, mass {mass} Msun; run: {L}, {M}")
    groups = [("gas", "particle_ids"), ("dark_matter", "particle_ids"),
              ("sinks", "tracer_ids"), ("stars", "particle_ids")]
    n = 0
    for name, id_name in groups:
        g = getattr(data, name)
        ids = np.asarray(getattr(g, id_name).value, dtype=np.int64)
        n += len(ids)
        label = f"swiftsimio {name}"
        pos = g.coordinates
        compare(errors, label, ids, pos.value - shift, want, "pos", RTOL_RAW, np)
        kpc = pos.to(unyt.kpc).value - shift * L
        compare(errors, label + " [kpc]", ids, kpc, want, "pos", RTOL_UNITS, np, L)
        compare(errors, label, ids, g.masses.value, want, "mass", RTOL_RAW, np)
        msun = g.masses.to(unyt.Msun).value
        compare(errors, label + " [Msun]", ids, msun, want, "mass", RTOL_UNITS, np, M)
        if name in ("gas", "sinks"):
            densities = g.densities if name == "gas" else g.tracer_densities
            compare(errors, label, ids, densities.value, want, "rho", RTOL_RAW, np)
            rho = densities.to(unyt.Msun / unyt.kpc**3).value
            compare(errors, label + " [Msun/kpc^3]", ids, rho, want, "rho", RTOL_UNITS, np, M / L**3)
    if n != len(want["id"]):
        errors.append(f"swiftsimio: {n} particles, TIPSY {len(want['id'])}")
    print(f"swiftsimio: {n} particles; units {data.metadata.units.length}, {data.metadata.units.mass}")


def check_yt(yt, np, h5, want, shift, units, errors):
    ds = yt.load(h5)
    if type(ds).__name__ != "SwiftDataset":
        errors.append(f"yt loaded {type(ds).__name__}, not its SWIFT frontend")
        return
    L, M = units["length_kpc"], units["mass_msun"]
    ad = ds.all_data()
    n = 0
    for ptype, id_name in [("PartType0", "ParticleIDs"), ("PartType1", "ParticleIDs"),
                           ("PartType3", "TracerIDs"), ("PartType4", "ParticleIDs")]:
        ids = np.asarray(ad[ptype, id_name].d, dtype=np.int64)
        n += len(ids)
        label = f"yt {ptype}"
        pos = ad[ptype, "Coordinates"]
        compare(errors, label, ids, pos.in_units("code_length").d - shift, want, "pos", RTOL_RAW, np)
        compare(errors, label + " [kpc]", ids, pos.in_units("kpc").d - shift * L, want, "pos", RTOL_UNITS, np, L)
        compare(errors, label + " [Msun]", ids, ad[ptype, "Mass"].in_units("Msun").d, want, "mass", RTOL_UNITS, np, M)
    ids = np.asarray(ad["PartType0", "ParticleIDs"].d, dtype=np.int64)
    rho = ad["PartType0", "Densities"].in_units("Msun/kpc**3").d
    compare(errors, "yt PartType0 [Msun/kpc^3]", ids, rho, want, "rho", RTOL_UNITS, np, M / L**3)
    if n != len(want["id"]):
        errors.append(f"yt: {n} particles, TIPSY {len(want['id'])}")
    # a density projection through the whole box holds the gas mass
    prj = yt.ProjectionPlot(ds, "z", ("gas", "density"), buff_size=(256, 256))
    image = np.asarray(prj.frb["gas", "density"].in_units("Msun/kpc**2").d)
    width = ds.domain_width.in_units("kpc").d
    mass = image.sum() * (width[0] / image.shape[0]) * (width[1] / image.shape[1])
    gas_mass = ad["PartType0", "Mass"].in_units("Msun").d.sum()
    if not (np.isfinite(image).all() and image.max() > 0):
        errors.append("yt density projection: empty or not finite")
    elif abs(mass / gas_mass - 1) > 0.1:
        errors.append(f"yt density projection holds {mass:.4g} Msun, the gas {gas_mass:.4g}")
    print(f"yt: {n} particles; density projection {image.shape}: {mass:.5g} Msun of gas {gas_mass:.5g}")


def check_pynbody(pynbody, np, h5, want, shift, units, errors):
    s = pynbody.load(h5)
    if type(s).__name__ != "SwiftSnap":
        errors.append(f"pynbody loaded {type(s).__name__}, not a SWIFT snapshot")
        return
    L, M = units["length_kpc"], units["mass_msun"]
    raw = lambda a: np.asarray(a.view(np.ndarray), dtype=np.float64)
    fams = {f.name: s[f] for f in s.families()}
    for name in ("gas", "dm", "star"):
        if name not in fams:
            errors.append(f"pynbody: no {name} family")
            return
    n = 0
    for name, sub in fams.items():
        ids = np.asarray(sub["iord"], dtype=np.int64)
        n += len(ids)
        label = f"pynbody {name}"
        compare(errors, label, ids, raw(sub["pos"]) - shift, want, "pos", RTOL_RAW, np)
        kpc = raw(sub["pos"].in_units("kpc")) - shift * L
        compare(errors, label + " [kpc]", ids, kpc, want, "pos", RTOL_UNITS, np, L)
        compare(errors, label, ids, raw(sub["mass"]), want, "mass", RTOL_RAW, np)
    gas = s.gas
    ids = np.asarray(gas["iord"], dtype=np.int64)
    compare(errors, "pynbody gas rho", ids, raw(gas["rho"]), want, "rho", RTOL_RAW, np)
    rho = raw(gas["rho"].in_units("Msol kpc**-3"))
    compare(errors, "pynbody gas rho [Msun/kpc^3]", ids, rho, want, "rho", RTOL_UNITS, np, M / L**3)
    # tracers (PartType3, TracerIDs) stay out of pynbody's dark matter
    print(f"pynbody: {n} particles in {sorted(fams)}; s.gas['rho'] in {gas['rho'].units}")


if __name__ == "__main__":
    sys.exit(main(sys.argv))
