"""Independent readers on tunnelrecon's outputs: laspy (+lazrs) for LAS/LAZ
with Extra Bytes, plyfile for binary PLY. Exits non-zero on any mismatch."""
import sys
from pathlib import Path

import laspy
import numpy as np
from plyfile import PlyData

d = Path(sys.argv[1])
n = 100_000
i = np.arange(n)
want_x = 350_000.0 + i * 1e-3
failures = 0


def check(name, ok, detail=""):
    global failures
    print(("ok   " if ok else "FAIL ") + name + (f" ({detail})" if detail else ""))
    failures += 0 if ok else 1


for ext in ["las", "laz"]:
    f = laspy.read(d / f"sample.{ext}")
    check(f"{ext}: version 1.4, point format 6", (f.header.version.major, f.header.version.minor, f.header.point_format.id) == (1, 4, 6))
    check(f"{ext}: point count", len(f.points) == n, str(len(f.points)))
    extra = list(f.point_format.extra_dimension_names)
    check(f"{ext}: extra dimensions", extra == ["image_row", "image_col", "c2c_distance"], str(extra))
    check(f"{ext}: image_row values", np.array_equal(np.asarray(f.image_row), i % 6144))
    check(f"{ext}: image_col values", np.array_equal(np.asarray(f.image_col), i // 6144))
    check(f"{ext}: c2c_distance values", np.allclose(np.asarray(f.c2c_distance), i * 1e-6 - 0.01, atol=1e-12))
    check(f"{ext}: x within LAS resolution", np.max(np.abs(np.asarray(f.x) - want_x)) <= 5.1e-5)
    check(f"{ext}: intensity", np.array_equal(np.asarray(f.intensity), (i * 7) % 65536))

p = PlyData.read(str(d / "sample.ply"))
v = p["vertex"]
check("ply: vertex count", v.count == n, str(v.count))
check("ply: properties", [q.name for q in v.properties] == ["x", "y", "z", "intensity", "image_row", "image_col", "c2c_distance"])
check("ply: x exact", np.array_equal(v["x"], want_x))
check("ply: image_row", np.array_equal(v["image_row"], i % 6144))
sys.exit(1 if failures else 0)
