"""tunnelrecon from Python: numpy in and out for the library's parts, and
``tunnelrecon.dask.run`` of a survey on a Dask cluster.

Errors are :class:`BadInputError` (a :class:`ValueError`: bad input, named
by file, line or key, what the ``tunnelrecon`` binary exits 2 for) or
:class:`TunnelreconError` (anything else, exit code 1), carrying the binary's
message. Long calls release the GIL.

>>> import numpy as np, tunnelrecon
>>> t = np.linspace(0, 2 * np.pi, 100, endpoint=False)
>>> fit = tunnelrecon.fit_ellipse(np.c_[5 * np.cos(t), 4 * np.sin(t)])
>>> round(fit["a_m"], 6), round(fit["b_m"], 6)
(5.0, 4.0)
"""

import json
import os
import re
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np

from . import _native
from ._native import BadInputError, TunnelreconError, __version__

PathLike = Union[str, "os.PathLike[str]"]

__all__ = [
    "BadInputError",
    "TunnelreconError",
    "__version__",
    "calibrate",
    "compare",
    "fit_ellipse",
    "load_record",
    "map_pixels",
    "profile",
    "read_cloud",
    "sections",
    "sensors",
]


def _p(path: PathLike) -> str:
    return os.fspath(path)


def read_cloud(path: PathLike) -> Dict[str, np.ndarray]:
    """Read a point cloud (LAS/LAZ, E57, PLY, XYZ/CSV) as tunnelrecon reads it.

    Returns ``{"x", "y", "z"}`` (float64, metres, the file's world
    coordinates with its scale and offset applied) and ``"intensity"``
    (uint16, 0 when the file has none), one entry per point in file order.
    """
    return _native.read_cloud(_p(path))


def _points2(a: Any, what: str) -> np.ndarray:
    arr = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
    if arr.ndim != 2 or arr.shape[1] != 2:
        raise BadInputError(f"{what}: an (N, 2) array is needed, not shape {arr.shape}")
    return arr


def fit_ellipse(
    xy: Any, sector_deg: Optional[Tuple[float, float]] = None, plain: bool = False
) -> Dict[str, Any]:
    """Fit an ellipse to one cross-section, as ``tunnelrecon fit-ellipse``.

    ``xy`` is an (N, 2) array of section points (m). From 50 points on the
    robust fit rejects clutter (``sector_deg=(FROM, TO)``: only points in
    that sector about the centre, degrees ccw from +x); fewer points, or
    ``plain=True``, get the plain orthogonal-distance fit.

    Returns the command's JSON keys: ``a_m, b_m, phi_rad, x0_m, y0_m, rms_m,
    mse_m2, radial_error_pct, n_points, n_inliers, method, std`` (a dict of
    the five parameters' standard deviations) and ``center_world`` (None:
    the points are 2-D).
    """
    arr = _points2(xy, "xy")
    sector = None if sector_deg is None else (float(sector_deg[0]), float(sector_deg[1]))
    return json.loads(_native.fit_ellipse_json(arr, sector, bool(plain)))


def profile(survey_toml: PathLike, out_dir: PathLike) -> Dict[str, Any]:
    """Run the profile stage (``tunnelrecon profile``) into ``out_dir``.

    Writes profile.json, sections.csv, blocks.csv and the figures; returns
    profile.json's record as a dict (see :func:`sections` for the sections
    as arrays).
    """
    _native.profile(_p(survey_toml), _p(out_dir))
    return load_record(out_dir, "profile")


def calibrate(
    survey_toml: PathLike, out_dir: PathLike, image: Optional[str] = None
) -> Dict[str, Dict[str, Any]]:
    """Calibrate every image of the survey (or ``image``) into ``out_dir``
    (``tunnelrecon calibrate``; the profile stage must have run there).

    Returns the sensor records written, by image id.
    """
    ids = _native.calibrate(_p(survey_toml), _p(out_dir), image)
    return {i: load_record(out_dir, "sensor", i) for i in ids}


def map_pixels(run_dir: PathLike, image_id: str, pixels: Any) -> np.ndarray:
    """World points of pixels of a calibrated image, as ``tunnelrecon measure``
    maps them.

    ``pixels`` is an (N, 2) array of fractional ``[row, col]`` (row: the
    sensor pixel, col: the scan line; centres at integers). Returns an
    (N, 3) float64 array of world points (m); a pixel outside the image or
    whose ray misses the lining gives a row of NaN.
    """
    arr = _points2(pixels, "pixels")
    return _native.map_pixels(_p(run_dir), image_id, arr)


def load_record(run_dir: PathLike, record: str, key: Union[str, int, None] = None) -> Dict[str, Any]:
    """One record of a run folder as a dict, read through tunnelrecon's typed
    records (so a malformed or newer file is refused by name).

    ``record``: ``"profile"``, ``"sensor"`` (key: image id), ``"seams"``,
    ``"ortho"``, ``"compare"`` (key: block) or ``"stage"`` (key: stage name).
    """
    return json.loads(_native.load_record_json(_p(run_dir), record, None if key is None else str(key)))


def _columns(rows: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    out: Dict[str, Any] = {}
    if not rows:
        return out
    for k in rows[0]:
        vals = [r.get(k) for r in rows]
        if all(v is None or isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            out[k] = np.array([np.nan if v is None else v for v in vals], dtype=np.float64)
            if all(isinstance(v, int) for v in vals):
                out[k] = out[k].astype(np.int64)
        elif all(isinstance(v, list) and all(isinstance(x, (int, float)) for x in v) for v in vals) and len(
            {len(v) for v in vals}
        ) == 1:
            out[k] = np.array(vals, dtype=np.float64)
        elif all(isinstance(v, dict) for v in vals):
            for kk, arr in _columns(vals).items():
                out[f"{k}.{kk}"] = arr
        else:
            out[k] = vals
    return out


def sections(run_dir: PathLike) -> Dict[str, Any]:
    """The fitted cross-sections of a run folder's profile.json as columns:
    numpy arrays for the numbers (``block``, ``section``, ``chainage_m``,
    ``a_m``, ``b_m``, ``phi_rad``, ``x0_m``, ``y0_m``, ``rms_m``, ...,
    ``center_world`` (N, 3), ``std.a_m``, ...), one entry per section.
    """
    return _columns(load_record(run_dir, "profile")["sections"])


def sensors(run_dir: PathLike) -> Dict[str, Dict[str, Any]]:
    """Every sensor record of a run folder (DIR/sensors/<image>.json), by image id."""
    return {i: load_record(run_dir, "sensor", i) for i in _native.sensor_ids(_p(run_dir))}


def compare(run_dir: PathLike) -> Dict[int, Dict[str, Any]]:
    """Every comparison record of a run folder (DIR/compare/block-KK.json:
    C2C and M3C2 statistics against the MLS cloud), by block."""
    d = os.path.join(_p(run_dir), "compare")
    blocks = sorted(
        int(m.group(1)) for m in (re.fullmatch(r"block-(\d+)\.json", f) for f in _listdir(d)) if m
    )
    return {k: load_record(run_dir, "compare", k) for k in blocks}


def _listdir(d: str) -> List[str]:
    try:
        return os.listdir(d)
    except FileNotFoundError:
        return []
