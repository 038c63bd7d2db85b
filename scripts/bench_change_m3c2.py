"""Issue 17's M3C2 side by side with py4dgeo on the change's own core points
and parameters, in one run, by hand (scripts/bench-change-m3c2.sh makes the
data and calls this).

Usage: bench_change_m3c2.py SIM_A SIM_B RUN_A CHANGE_DIR TUNNELRECON OUTDIR

For every block and scale of CHANGE_DIR/change.json: the core points are
the change's own (read back from its m3c2-block-KK[-broad].laz), epoch B's
MLS cloud is moved by the change's registration (p_A = R p_B + t), both
epochs' lining points are those within 0.2 m of the block's core grid (the
change keeps those within 0.2 m of the profile), written once and read back
so that both tools get the same numbers; the parameters are the scale's
(normal radius, cylinder radius, half-length, registration error). Ours:
`tunnelrecon compare --method m3c2` (the function `change` calls), its
computing time from its report and its peak memory from /usr/bin/time;
py4dgeo's: trees, normals and cylinders timed in a process of its own,
peak memory from getrusage. The distances are compared with the signs
aligned (py4dgeo orients its normals along one vector, ours toward the
axis); where the two tools' cylinders hold different numbers of points,
a brute-force count on a sample of those core points says which is right.""" 
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import laspy
import numpy as np
from scipy.spatial import cKDTree

SCALES = {"local": (0.2, 0.1, 0.1), "broad": (0.5, 0.5, 0.1)}  # the change's defaults (survey::change_stage)


def read_xyz(path):
    f = laspy.read(path)
    return np.vstack([f.x, f.y, f.z]).T


def write_las(path, xyz):
    h = laspy.LasHeader(point_format=6, version="1.4")
    h.offsets = np.floor(xyz.mean(axis=0))
    h.scales = [0.0001] * 3
    o = laspy.LasData(h)
    o.x, o.y, o.z = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    o.write(path)


def py4dgeo_child(a, b, core, out, nr, cr, md, reg):
    """run in a process of its own: its peak memory is py4dgeo's"""
    import py4dgeo

    ea, eb = py4dgeo.Epoch(read_xyz(a)), py4dgeo.Epoch(read_xyz(b))
    c = np.loadtxt(core)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t = time.time()
    ea.build_kdtree()
    eb.build_kdtree()
    alg = py4dgeo.M3C2(epochs=(ea, eb), corepoints=c, normal_radii=(nr,), cyl_radius=cr, max_distance=md, registration_error=reg)
    d, unc = alg.run()
    secs = time.time() - t
    np.savez(out, d=d, lod=unc["lodetection"], n=alg.directions(), n1=unc["num_samples1"])
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"seconds": secs, "peak_mb": peak / 1024, "loaded_mb": base / 1024}))


def main():
    if sys.argv[1] == "--py4dgeo":
        py4dgeo_child(*sys.argv[2:6], *map(float, sys.argv[6:10]))
        return
    sim_a, sim_b, run_a, chg, exe, out = map(Path, sys.argv[1:7])
    out.mkdir(parents=True, exist_ok=True)
    j = json.loads((chg / "change.json").read_text())
    reg = j["registration"]
    R, t = np.array(reg["rotation"]), np.array(reg["translation_m"])
    pa = np.vstack([read_xyz(p) for p in sorted((sim_a / "cloud").glob("*.laz"))])
    pb = np.vstack([read_xyz(p) for p in sorted((sim_b / "cloud").glob("*.laz"))]) @ R.T + t
    rows = []
    for blk in j["blocks"]:
        k, scale = blk["block"], blk["scale"]
        nr, cr, md = SCALES[scale]
        core = read_xyz(chg / blk["m3c2"])
        local = next(b for b in j["blocks"] if b["block"] == k and b["scale"] == "local")
        tree = cKDTree(read_xyz(chg / local["m3c2"]))
        tag = f"block-{k:02d}-{scale}"
        a, b, c = out / f"{tag}-a.las", out / f"{tag}-b.las", out / f"{tag}-core.xyz"
        for pts, path in [(pa, a), (pb, b)]:
            near = np.isfinite(tree.query(pts, distance_upper_bound=0.2)[0])
            write_las(path, pts[near])
        np.savetxt(c, core, fmt="%.5f")
        rep, res = out / f"{tag}-ours.json", out / f"{tag}-ours.las"
        tv = subprocess.run(["/usr/bin/time", "-v", str(exe), "-q", "compare", str(a), str(b), "--method", "m3c2", "--core-points", str(c),
                             "--normal-radius", str(nr), "--cylinder-radius", str(cr), "--max-depth", str(md),
                             "--registration-error", str(reg["registration_error_m"]), "--profile", str(run_a / "profile.json"),
                             "--out", str(res), "--report", str(rep)], check=True, capture_output=True, text=True)
        ours_mb = next(int(l.split()[-1]) for l in tv.stderr.splitlines() if "Maximum resident" in l) / 1024
        ours_s = json.loads(rep.read_text())["timing_s"]["compute"]
        npz = out / f"{tag}-py4dgeo.npz"
        p = subprocess.run([sys.executable, __file__, "--py4dgeo", str(a), str(b), str(c), str(npz), str(nr), str(cr), str(md),
                            str(reg["registration_error_m"])], check=True, capture_output=True, text=True)
        py = json.loads(p.stdout.strip().splitlines()[-1])
        q = np.load(npz)
        f = laspy.read(res)
        ours_d = np.array(f["m3c2_distance"], dtype=float)
        ours_n = np.vstack([f["nx"], f["ny"], f["nz"]]).T
        sign = np.sign(np.einsum("ij,ij->i", ours_n, q["n"]))
        both = np.isfinite(ours_d) & np.isfinite(q["d"]) & (sign != 0)
        diff = np.abs(ours_d[both] - sign[both] * q["d"][both])
        # where the two tools' cylinders hold different numbers of epoch A's points:
        # brute force on a sample of those (our normal, |h| <= half-length, r <= radius)
        ours_n1 = np.array(f["n1"], dtype=float)
        differ = np.where(ours_n1 != q["n1"])[0]
        pa_blk = read_xyz(a)
        brute_ours = brute_py = 0
        for i in differ[:: max(1, len(differ) // 20)][:20]:
            v = pa_blk - core[i]
            h = v @ ours_n[i]
            r = np.linalg.norm(v - np.outer(h, ours_n[i]), axis=1)
            n = int(((np.abs(h) <= md) & (r <= cr)).sum())
            brute_ours += n == ours_n1[i]
            brute_py += n == q["n1"][i]
        sampled = len(differ[:: max(1, len(differ) // 20)][:20])
        row = {"block": k, "scale": scale, "core": len(core), "points_a": int(laspy.read(a).header.point_count),
               "points_b": int(laspy.read(b).header.point_count), "ours_s": ours_s, "py4dgeo_s": py["seconds"],
               "ratio": py["seconds"] / ours_s, "ours_peak_mb": ours_mb, "py4dgeo_peak_mb": py["peak_mb"],
               "py4dgeo_loaded_mb": py["loaded_mb"], "with_data_ours": int(np.isfinite(ours_d).sum()),
               "with_data_py4dgeo": int(np.isfinite(q["d"]).sum()), "median_abs_diff_mm": float(np.median(diff) * 1e3),
               "within_0.1mm": float((diff < 1e-4).mean()), "cylinder_counts_differ": len(differ),
               "brute_force_agrees_ours": f"{brute_ours}/{sampled}", "brute_force_agrees_py4dgeo": f"{brute_py}/{sampled}"}
        rows.append(row)
        print(json.dumps(row), flush=True)
    tot_o, tot_p = sum(r["ours_s"] for r in rows), sum(r["py4dgeo_s"] for r in rows)
    print(f"M3C2 on the change's core points ({sum(r['core'] for r in rows)} in {len(rows)} maps): tunnelrecon {tot_o:.2f} s, "
          f"py4dgeo {tot_p:.2f} s, ratio py4dgeo/tunnelrecon {tot_p / tot_o:.2f}x; peak memory tunnelrecon "
          f"{max(r['ours_peak_mb'] for r in rows):.0f} MB (whole command), py4dgeo {max(r['py4dgeo_peak_mb'] for r in rows):.0f} MB")
    (out / "summary.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
