"""Benchmarks of issue 6 against the reference tools, in one run, by hand:
C2C of 2 M against 2 M points (tunnelrecon vs CloudCompare -C2C_DIST) and
M3C2 with ~100 k core points (tunnelrecon vs py4dgeo, both computing their
normals). Usage: bench_compare.py REFERENCE.laz OUTDIR TUNNELRECON
(the compared cloud is the reference with 3 mm of fresh noise: a second survey)."""
import json
import subprocess
import sys
import time
from pathlib import Path

import laspy
import numpy as np
import py4dgeo

ref_path, out, exe = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
out.mkdir(parents=True, exist_ok=True)
f = laspy.read(ref_path)
ref = np.vstack([f.x, f.y, f.z]).T
rng = np.random.default_rng(7)
cmp_ = ref + rng.normal(0.0, 0.003, ref.shape)
cmp_path = out / "compared.las"
h = laspy.LasHeader(point_format=6, version="1.4")
h.offsets = f.header.offsets
h.scales = [0.0001] * 3
o = laspy.LasData(h)
o.x, o.y, o.z = cmp_[:, 0], cmp_[:, 1], cmp_[:, 2]
o.write(cmp_path)
print(f"{len(ref)} reference points, {len(cmp_)} compared points")

# C2C
rep = out / "c2c.json"
t = time.time()
subprocess.run([exe, "-q", "compare", str(ref_path), str(cmp_path), "--method", "c2c", "--out", str(out / "c2c.las"), "--report", str(rep)], check=True)
t_ours = time.time() - t
j = json.loads(rep.read_text())
np.savetxt(out / "ref.asc", ref, fmt="%.4f")
np.savetxt(out / "cmp.asc", cmp_, fmt="%.4f")
t = time.time()
log = subprocess.run(["CloudCompare", "-SILENT", "-AUTO_SAVE", "OFF", "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "cmp.asc"), "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "ref.asc"), "-C2C_DIST"],
                     check=True, env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}, capture_output=True, text=True)
t_cc = time.time() - t
t = time.time()
subprocess.run(["CloudCompare", "-SILENT", "-AUTO_SAVE", "OFF", "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "cmp.asc"), "-O", "-GLOBAL_SHIFT", "AUTO", str(out / "ref.asc")],
               check=True, env={"QT_QPA_PLATFORM": "offscreen", "PATH": "/usr/bin:/bin"}, capture_output=True, text=True)
t_cc_load = time.time() - t
print(f"C2C: tunnelrecon {t_ours:.2f} s whole command ({j['timing_s']['read']:.2f} s reading LAS, {j['timing_s']['compute']:.2f} s computing); "
      f"CloudCompare {t_cc:.2f} s whole command, of which {t_cc_load:.2f} s loading the ASCII files, so {t_cc - t_cc_load:.2f} s computing; "
      f"compute ratio CloudCompare/tunnelrecon {(t_cc - t_cc_load) / j['timing_s']['compute']:.1f}x")

# M3C2 with ~100 k core points, both computing normals
_, first = np.unique(np.floor((ref - ref[0]) / 0.077).astype(np.int64), axis=0, return_index=True)
core = ref[np.sort(first)] + np.array([0.00137, -0.00071, 0.00113])
np.savetxt(out / "core.xyz", core, fmt="%.5f")
rep = out / "m3c2.json"
t = time.time()
subprocess.run([exe, "-q", "compare", str(ref_path), str(cmp_path), "--method", "m3c2", "--core-points", str(out / "core.xyz"), "--normal-radius", "0.1",
                "--cylinder-radius", "0.05", "--max-depth", "0.3", "--out", str(out / "m3c2.las"), "--report", str(rep)], check=True)
t_ours = time.time() - t
j = json.loads(rep.read_text())
e1, e2 = py4dgeo.Epoch(ref), py4dgeo.Epoch(cmp_)
t = time.time()
e1.build_kdtree()
e2.build_kdtree()
alg = py4dgeo.M3C2(epochs=(e1, e2), corepoints=core, normal_radii=(0.1,), cyl_radius=0.05, max_distance=0.3)
d, unc = alg.run()
t_py = time.time() - t
print(f"M3C2, {len(core)} core points: tunnelrecon {j['timing_s']['compute']:.2f} s computing (normals, cylinders, trees) of {t_ours:.2f} s whole command; "
      f"py4dgeo {t_py:.2f} s (trees, normals, cylinders); ratio py4dgeo/tunnelrecon {t_py / j['timing_s']['compute']:.2f}x")
