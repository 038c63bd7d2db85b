"""Independent readers on a run's outputs: laspy on a reconstructed image
cloud (point count, extra dimensions image_row and image_col), tifffile on
the simulated images and the orthophoto (shape, dtype), the sidecar JSON."""
import json
import sys
from pathlib import Path

import laspy
import numpy as np
import tifffile

sim, run = Path(sys.argv[1]), Path(sys.argv[2])
failures = 0


def check(name, ok, detail=""):
    global failures
    print(("ok   " if ok else "FAIL ") + name + (f" ({detail})" if detail else ""))
    failures += 0 if ok else 1


c = laspy.read(run / "clouds" / "rw-cam02-b00.laz")
check("image cloud: 2048 x 3000 points", len(c.points) == 2048 * 3000, str(len(c.points)))
extra = list(c.point_format.extra_dimension_names)
check("image cloud: extra dimensions image_row, image_col", extra == ["image_row", "image_col"], str(extra))
rows, cols = np.asarray(c.image_row), np.asarray(c.image_col)
check("image cloud: image_row spans the sensor", rows.min() == 0 and rows.max() == 2047)
check("image cloud: image_col spans the scan lines", cols.min() == 0 and cols.max() == 2999)
check("image cloud: UTM-sized coordinates", 3.4e5 < float(np.asarray(c.x).mean()) < 3.6e5)

img = tifffile.imread(sim / "images" / "rw-cam02-b00.tif")
check("simulated image: 2048 rows (pixels) x 3000 columns (lines), 8 bit", img.shape == (2048, 3000) and img.dtype == np.uint8, f"{img.shape} {img.dtype}")
img = tifffile.imread(sim / "images" / "lw-cam01-b00.tif")
check("simulated image: 16 bit", img.dtype == np.uint16, str(img.dtype))
side = json.loads((run / "ortho" / "block-00.json").read_text())
o = tifffile.imread(run / "ortho" / "block-00.tif")
check("ortho: tifffile reads it with the sidecar's size", o.shape == (side["height_px"], side["width_px"]), f"{o.shape}")
check("ortho: 16 bit, mostly covered", o.dtype == np.uint16 and (o > 0).mean() > 0.8, f"{(o > 0).mean():.3f}")
check("ortho sidecar keys", all(k in side for k in ["resolution_m", "chainage_origin_m", "arc_origin_m"]))
sys.exit(1 if failures else 0)
