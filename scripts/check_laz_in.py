"""laspy (+lazrs), an independent LASzip writer, writes LAZ in point formats
1, 3, 6, 7 and 8 (three chunks each, extra bytes on format 6); tunnelrecon
must read every point (its pre-decoding chunk checks pass on real files).
Usage: check_laz_in.py DIR TUNNELRECON_BINARY. Exits non-zero on a mismatch."""
import subprocess
import sys
from pathlib import Path

import laspy
import numpy as np
from plyfile import PlyData

d, exe = Path(sys.argv[1]), sys.argv[2]
d.mkdir(parents=True, exist_ok=True)
n = 120_001
i = np.arange(n)
failures = 0
for fmt, ver in [(1, "1.2"), (3, "1.2"), (6, "1.4"), (7, "1.4"), (8, "1.4")]:
    h = laspy.LasHeader(point_format=fmt, version=ver)
    h.scales, h.offsets = [0.001] * 3, [350_000, 4_800_000, 500]
    if fmt == 6:
        h.add_extra_dim(laspy.ExtraBytesParams(name="image_row", type=np.uint16))
    las = laspy.LasData(h)
    las.x = 350_000 + i * 0.001
    las.y = 4_800_000 + np.sin(i * 1e-3) * 5
    las.z = 500 + np.cos(i * 1e-3) * 5
    las.intensity = (i * 7) % 65536
    if fmt == 6:
        las.image_row = i % 6144
    src, out = d / f"laspy-fmt{fmt}.laz", d / f"laspy-fmt{fmt}.ply"
    las.write(src)
    # SOR with an infinite threshold keeps every point, in order; PLY keeps the doubles
    r = subprocess.run([exe, "-q", "sor", "--sigma", "1e9", str(src), str(out)], capture_output=True, text=True)
    if r.returncode != 0:
        print(f"FAIL fmt {fmt}: exit {r.returncode}: {r.stderr.strip()}")
        failures += 1
        continue
    v = PlyData.read(str(out))["vertex"]
    back = np.column_stack([v["x"], v["y"], v["z"]])
    if len(back) != n:
        print(f"FAIL fmt {fmt}: {len(back)} of {n} points read")
        failures += 1
        continue
    err = np.max(np.abs(back - np.column_stack([np.asarray(las.x), np.asarray(las.y), np.asarray(las.z)])))
    ok = len(back) == n and err < 1e-6 and np.array_equal(v["intensity"], np.asarray(las.intensity))
    print(("ok   " if ok else "FAIL ") + f"laspy LAZ point format {fmt}: {len(back)} of {n} points read, max error {err:.1e} m")
    failures += 0 if ok else 1
sys.exit(1 if failures else 0)
