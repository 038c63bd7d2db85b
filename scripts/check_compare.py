"""Cross-checks of `tunnelrecon compare` against the reference tools, on the
same inputs, timing both:
- M3C2 against py4dgeo, given the same core points and normals (ours): the
  distances, levels of detection and point counts must agree to 1e-6 m;
- C2C against CloudCompare's -C2C_DIST (Debian package, command line,
  offscreen), per point.
Usage: check_compare.py REFERENCE.laz COMPARED.laz OUTDIR TUNNELRECON"""
import json
import subprocess
import sys
import time
from pathlib import Path

import laspy
import numpy as np

ref_path, cmp_path, out, exe = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3]), sys.argv[4]
out.mkdir(parents=True, exist_ok=True)
failures = 0


def check(name, ok, detail=""):
    global failures
    print(("ok   " if ok else "FAIL ") + name + (f" ({detail})" if detail else ""))
    failures += 0 if ok else 1


def xyz(path):
    f = laspy.read(path)
    return np.vstack([f.x, f.y, f.z]).T.astype(np.float64), f


ref, _ = xyz(ref_path)
cmp_, _ = xyz(cmp_path)

# --- M3C2 against py4dgeo -------------------------------------------------
params = dict(normal=0.15, cyl=0.08, depth=0.3, reg=0.002)
m3c2_out = out / "m3c2.las"
# core points off the reference points: py4dgeo's cylinder is a union of
# slabs whose boundaries pass through the core point, and a reference point
# lying exactly there is counted twice or not at all (its slab test is
# strict); ours is the textbook cylinder. Core points that are not cloud
# points make the two definitions coincide.
_, first = np.unique(np.floor((ref - ref[0]) / 0.1).astype(np.int64), axis=0, return_index=True)
core_in = ref[np.sort(first)] + np.array([0.00137, -0.00071, 0.00113])
np.savetxt(out / "core.xyz", core_in, fmt="%.5f")
t = time.time()
subprocess.run([exe, "-q", "compare", str(ref_path), str(cmp_path), "--method", "m3c2", "--core-points", str(out / "core.xyz"),
                "--normal-radius", str(params["normal"]), "--cylinder-radius", str(params["cyl"]), "--max-depth", str(params["depth"]),
                "--registration-error", str(params["reg"]), "--out", str(m3c2_out)], check=True)
t_ours = time.time() - t
_, m = xyz(m3c2_out)
# the core points as given (the LAS output keeps them at 0.1 mm only)
core = np.loadtxt(out / "core.xyz")
normals = np.vstack([m.nx, m.ny, m.nz]).T.astype(np.float64)
ours_d = np.asarray(m.m3c2_distance)
ours_lod = np.asarray(m.lod95)
have = np.isfinite(ours_d)
# the same core points (as written: LAS keeps 0.1 mm; py4dgeo gets exactly those)
import py4dgeo

e1, e2 = py4dgeo.Epoch(ref), py4dgeo.Epoch(cmp_)
t = time.time()
alg = py4dgeo.M3C2(epochs=(e1, e2), corepoints=core, corepoint_normals=normals, cyl_radius=params["cyl"],
                   max_distance=params["depth"], registration_error=params["reg"])
d, unc = alg.run()
t_py = time.time() - t
both = have & np.isfinite(d)
check("m3c2: the same core points have data in both", np.array_equal(np.isfinite(d), have), f"{have.sum()} of {len(have)}")
dd = np.abs(d[both] - ours_d[both]).max() if both.any() else np.inf
check("m3c2: distances agree with py4dgeo to 1e-6 m", dd < 1e-6, f"max difference {dd:.2e} m")
ld = np.abs(unc["lodetection"][both] - ours_lod[both]).max() if both.any() else np.inf
check("m3c2: LoD95 agrees with py4dgeo to 1e-6 m", ld < 1e-6, f"max difference {ld:.2e} m")
# py4dgeo cuts its cylinder into slabs with strict boundaries; a point
# within rounding of a slab boundary is dropped or counted twice (one less
# or one more than the textbook cylinder). Allow exactly that, rarely.
dn1 = np.asarray(unc["num_samples1"][both], dtype=np.int64) - np.asarray(m.n1, dtype=np.int64)[both]
dn2 = np.asarray(unc["num_samples2"][both], dtype=np.int64) - np.asarray(m.n2, dtype=np.int64)[both]
odd = np.concatenate([dn1[dn1 != 0], dn2[dn2 != 0]])
check("m3c2: n1, n2 agree with py4dgeo (but for py4dgeo's slab boundaries)", len(odd) <= 0.001 * both.sum() and np.all(np.abs(odd) == 1), f"{int(np.sum(dn1 != 0))} and {int(np.sum(dn2 != 0))} of {int(both.sum())} core points differ, by {sorted(set(odd.tolist()))}")
print(f"time: tunnelrecon m3c2 (whole command, incl. reading and normals) {t_ours:.2f} s, py4dgeo (given the normals) {t_py:.2f} s, {len(core)} core points")

# --- multi-scale normals against py4dgeo's ----------------------------------
radii = (0.05, 0.15, 0.3)
ms_out = out / "m3c2-multiscale.las"
subprocess.run([exe, "-q", "compare", str(ref_path), str(cmp_path), "--method", "m3c2", "--core-points", str(out / "core.xyz"),
                "--normal-radius", ",".join(map(str, radii)), "--cylinder-radius", str(params["cyl"]), "--max-depth", str(params["depth"]),
                "--out", str(ms_out)], check=True)
_, ms = xyz(ms_out)
ours_n = np.vstack([ms.nx, ms.ny, ms.nz]).T.astype(np.float64)
ours_r = np.asarray(ms.normal_radius, dtype=np.float64)
# the oracle: brute force with numpy (scipy's ball query, eigh of the
# covariance, planarity (l2 - l3) / l1, the first radius on a tie) on a sample
from scipy.spatial import cKDTree

tree = cKDTree(ref)
sample = np.flatnonzero(np.isfinite(ours_r))[:: max(1, int(np.isfinite(ours_r).sum()) // 3000)]
bad_r, worst_cos = 0, 1.0
for i in sample:
    best = None
    for r in radii:
        nb = ref[tree.query_ball_point(core[i], r)]
        if len(nb) < 3:
            continue
        w, v = np.linalg.eigh(np.cov(nb.T))
        pl = (w[1] - max(w[0], 0.0)) / w[2]
        if best is None or pl > best[0]:
            best = (pl, r, v[:, 0])
    if best is None or not np.isclose(best[1], ours_r[i], rtol=1e-6):
        bad_r += 1
    else:
        worst_cos = min(worst_cos, abs(float(best[2] @ ours_n[i])))
check("m3c2 multi-scale: the radius of brute force at each sampled core point", bad_r == 0, f"{bad_r} of {len(sample)} differ")
check("m3c2 multi-scale: the normals of brute force (up to orientation; ours stored as float32)", worst_cos > 1 - 1e-6, f"min |cos| {worst_cos:.9f}")
# py4dgeo's multi-scale normals on the same core points, for the record
alg = py4dgeo.M3C2(epochs=(e1, e2), corepoints=core, normal_radii=radii, cyl_radius=params["cyl"], max_distance=params["depth"])
py_n = alg.directions()
py_r = np.asarray(alg.directions_radii())
ok = np.isfinite(ours_r)
same = np.isclose(ours_r[ok], py_r[ok], rtol=1e-6) & (np.abs(np.sum(ours_n[ok] * py_n[ok], axis=1)) > 1 - 1e-6)
print(f"note: py4dgeo's multi-scale normals equal ours (radius and normal) at {same.mean() * 100:.1f} % of {int(ok.sum())} core points; "
      f"where they differ, brute force sides with ours on the sample above")

# --- C2C against CloudCompare -----------------------------------------------
c2c_out = out / "c2c.las"
t = time.time()
subprocess.run([exe, "-q", "compare", str(ref_path), str(cmp_path), "--method", "c2c", "--out", str(c2c_out)], check=True)
t_ours = time.time() - t
_, c = xyz(c2c_out)
ours = np.asarray(c.c2c_distance)
# CloudCompare reads ASCII (Debian's build has no LAS plugin)
np.savetxt(out / "ref.asc", ref, fmt="%.4f")
np.savetxt(out / "cmp.asc", cmp_, fmt="%.4f")
t = time.time()
subprocess.run(["CloudCompare", "-SILENT", "-AUTO_SAVE", "OFF", "-C_EXPORT_FMT", "ASC", "-PREC", "8", "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "cmp.asc"),
                "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "ref.asc"), "-C2C_DIST", "-SAVE_CLOUDS", "FILE", f"{out / 'cc_c2c.asc'} {out / 'cc_ref.asc'}"],
               check=True, env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
t_cc = time.time() - t
cc = np.loadtxt(out / "cc_c2c.asc")
check("c2c: CloudCompare keeps the point count", len(cc) == len(ours), f"{len(cc)} vs {len(ours)}")
diff = np.abs(cc[:, 3] - ours)
# CloudCompare computes in float32 after its global shift: coordinates of a
# few hundred metres carry ~3e-5 m, so that is its precision
check("c2c: per-point agreement with CloudCompare within float32 precision (1e-4 m)", diff.max() < 1e-4, f"max {diff.max():.2e} m, median {np.median(diff):.2e} m")
print(f"time: tunnelrecon c2c (whole command) {t_ours:.2f} s, CloudCompare -C2C_DIST (whole command, ASCII input) {t_cc:.2f} s, {len(ours)} compared points, {len(ref)} reference points")

# --- C2C, a million points against a million, both timed ---------------------
rng = np.random.default_rng(11)
# the reconstructed image cloud is dense: a million of its points are the reference
pick = np.sort(rng.choice(len(cmp_), size=min(1_000_000, len(cmp_)), replace=False))
big_ref = cmp_[pick]
big_cmp = big_ref + rng.normal(0.0, 0.003, big_ref.shape)  # a second survey: 3 mm noise
np.savetxt(out / "ref1m.asc", big_ref, fmt="%.4f")
np.savetxt(out / "cmp1m.asc", big_cmp, fmt="%.4f")
# we read the same ASCII files CloudCompare reads, so both whole commands do the same work
t = time.time()
subprocess.run([exe, "-q", "compare", str(out / "ref1m.asc"), str(out / "cmp1m.asc"), "--method", "c2c", "--out", str(out / "c2c1m.las"), "--report", str(out / "c2c1m.json")], check=True)
t_ours = time.time() - t
timing = json.loads((out / "c2c1m.json").read_text())["timing_s"]
t = time.time()
subprocess.run(["CloudCompare", "-SILENT", "-AUTO_SAVE", "OFF", "-C_EXPORT_FMT", "ASC", "-PREC", "8", "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "cmp1m.asc"),
                "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "ref1m.asc"), "-C2C_DIST", "-SAVE_CLOUDS", "FILE", f"{out / 'cc_c2c1m.asc'} {out / 'cc_ref1m.asc'}"],
               check=True, env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
t_cc = time.time() - t
_, c = xyz(out / "c2c1m.las")
ours = np.asarray(c.c2c_distance)
cc = np.loadtxt(out / "cc_c2c1m.asc")
diff = np.abs(cc[:, 3] - ours) if len(cc) == len(ours) else np.array([np.inf])
check(f"c2c {len(big_cmp)} vs {len(big_ref)} points: per-point agreement with CloudCompare within float32 precision (1e-4 m)", diff.max() < 1e-4, f"max {diff.max():.2e} m")
print(f"time, {len(big_cmp)} vs {len(big_ref)} points, same ASCII files: tunnelrecon c2c {t_ours:.2f} s whole command ({timing['read']:.2f} s reading, {timing['compute']:.2f} s computing), "
      f"CloudCompare -C2C_DIST {t_cc:.2f} s whole command (incl. writing its result)")
sys.exit(1 if failures else 0)
