#!/usr/bin/env python3
"""Check that pynbody reads a galmix TIPSY snapshot as the writer meant it.

    python3 check_tipsy.py SNAPSHOT EXPECTED.txt

EXPECTED.txt (written by tests/pynbody.rs) holds one particle per line in file order
(gas block first, then dark, then star):

    family id mass x y z vx vy vz

with `#` comment lines. Values are the simulator's float64 state; the file stores float32,
so floats are compared with rtol 1e-6 (pynbody widens them to float64 on load) and IDs
(from the `.iord` aux array) exactly.

pynbody without a .param file gives the arrays kpc / 1e10 Msol default units, but their
values stay the file's raw numbers unless something converts them; we compare raw numbers
(plain ndarrays) and fail if pynbody found a .param file or changed the units.

Exit codes: 0 match, 1 mismatch, 2 usage or unreadable input, 3 pynbody unavailable.
"""

import sys

RTOL = 1e-6


def main(argv):
    if len(argv) != 3:
        print(f"usage: {argv[0]} SNAPSHOT EXPECTED.txt", file=sys.stderr)
        return 2
    snapshot, expected_path = argv[1], argv[2]

    try:
        import warnings

        import numpy as np
        import pynbody
    except Exception as e:  # ImportError, or a broken install (e.g. numpy ABI mismatch)
        print(f"pynbody unavailable: {type(e).__name__}: {e}")
        return 3

    expected = read_expected(expected_path)
    if expected is None:
        return 2

    with warnings.catch_warnings():
        # "No readable param file ...: using defaults" is expected here.
        warnings.simplefilter("ignore", RuntimeWarning)
        try:
            f = pynbody.load(snapshot)
        except Exception as e:
            print(f"pynbody.load({snapshot!r}) failed: {type(e).__name__}: {e}")
            return 1

    print(f"pynbody {pynbody.__version__}: {type(f).__name__}, {len(f)} particles")
    errors = []
    if "Tipsy" not in type(f).__name__:
        errors.append(f"loaded as {type(f).__name__}, not as a TIPSY snapshot")
    paramfile = getattr(f, "_paramfile", {}) or {}
    if "dKpcUnit" in paramfile:
        errors.append(
            f"pynbody used a .param file ({paramfile.get('filename')}); the check needs raw units"
        )
    if errors:
        return report(errors)

    fams = {fam.name: fam for fam in f.families()}
    n_total = sum(len(v["id"]) for v in expected.values())
    if len(f) != n_total:
        errors.append(f"total count: pynbody {len(f)}, expected {n_total}")
    for name in ("gas", "dm", "star"):
        want = expected.get(name)
        n_want = 0 if want is None else len(want["id"])
        n_got = len(f[fams[name]]) if name in fams else 0
        if n_got != n_want:
            errors.append(f"{name} count: pynbody {n_got}, expected {n_want}")
    if errors:
        return report(errors)

    # Whole snapshot (pynbody keeps TIPSY file order: gas, dm, star) and each family.
    views = [("all", f, concat(expected, np))]
    views += [(name, f[fams[name]], expected[name]) for name in ("gas", "dm", "star") if name in expected]
    for label, sub, want in views:
        got = raw_arrays(sub, np, errors, label)
        if got is None:
            continue
        for key in ("mass", "pos", "vel"):
            compare_float(errors, label, key, got[key], want[key], want["id"], np)
        if not np.issubdtype(got["iord"].dtype, np.integer):
            errors.append(f"{label} iord: dtype {got['iord'].dtype} is not an integer type")
        bad = np.nonzero(got["iord"] != want["id"])[0]
        if len(bad):
            i = bad[0]
            errors.append(
                f"{label} iord: {len(bad)} of {len(want['id'])} differ; "
                f"first at file index {i}: pynbody {got['iord'][i]}, expected {want['id'][i]}"
            )
    if errors:
        return report(errors)
    counts = ", ".join(f"{name} {len(v['id'])}" for name, v in expected.items())
    print(f"OK: {n_total} particles ({counts}) match in mass, pos, vel and iord")
    return 0


def read_expected(path):
    import numpy as np

    rows = {}
    try:
        with open(path) as fh:
            for lineno, line in enumerate(fh, 1):
                line = line.split("#")[0].strip()
                if not line:
                    continue
                parts = line.split()
                if len(parts) != 9 or parts[0] not in ("gas", "dm", "star"):
                    print(f"{path}:{lineno}: expected `family id mass x y z vx vy vz`, got {line!r}")
                    return None
                rows.setdefault(parts[0], []).append((int(parts[1]), [float(v) for v in parts[2:]]))
    except (OSError, ValueError) as e:
        print(f"{path}: {e}")
        return None
    out = {}
    for name, items in rows.items():
        ids = np.array([r[0] for r in items], dtype=np.int64)
        vals = np.array([r[1] for r in items], dtype=np.float64)
        out[name] = {"id": ids, "mass": vals[:, 0], "pos": vals[:, 1:4], "vel": vals[:, 4:7]}
    return out


def concat(expected, np):
    parts = [expected[n] for n in ("gas", "dm", "star") if n in expected]
    return {k: np.concatenate([p[k] for p in parts]) for k in ("id", "mass", "pos", "vel")}


def raw_arrays(sub, np, errors, label):
    """mass, pos, vel, iord of a (sub)snapshot as plain ndarrays in the file's units."""
    out = {}
    for key in ("mass", "pos", "vel", "iord"):
        try:
            arr = sub[key]
        except Exception as e:
            errors.append(f"{label} {key}: pynbody cannot load it: {type(e).__name__}: {e}")
            return None
        units = getattr(arr, "units", None)
        # Default units without a .param file; anything else means a conversion happened.
        if key != "iord" and units is not None and not is_default_unit(units, key):
            errors.append(f"{label} {key}: units {units}, not pynbody's raw defaults")
        out[key] = np.asarray(arr.view(np.ndarray))
    return out


def is_default_unit(units, key):
    """True when `units` is pynbody's no-param-file default for mass / pos / vel."""
    import pynbody

    want = {
        "mass": pynbody.units.Unit("1e10 Msol"),
        "pos": pynbody.units.Unit("kpc"),
        "vel": pynbody.units.Unit("G") ** (1, 2) * pynbody.units.Unit("1e10 Msol") ** (1, 2)
        * pynbody.units.Unit("kpc") ** (-1, 2),
    }[key]
    try:
        return abs(units.ratio(want) - 1.0) < 1e-6
    except Exception:
        return False


def compare_float(errors, label, key, got, want, ids, np):
    if got.shape != want.shape:
        errors.append(f"{label} {key}: shape {got.shape}, expected {want.shape}")
        return
    got64 = got.astype(np.float64)
    close = np.isclose(got64, want, rtol=RTOL, atol=0.0)
    if close.all():
        return
    bad = np.argwhere(~close)
    i = bad[0][0]
    rel = np.max(np.abs(got64 - want) / np.maximum(np.abs(want), 1e-300))
    errors.append(
        f"{label} {key}: {len(bad)} values differ beyond rtol {RTOL} (max rel {rel:.3g}); "
        f"first at file index {i} (id {ids[i]}): pynbody {got[i]}, expected {want[i]}"
    )


def report(errors):
    print("MISMATCH between pynbody and the galmix writer:")
    for e in errors:
        print(f"  - {e}")
    return 1


if __name__ == "__main__":
    sys.exit(main(sys.argv))
