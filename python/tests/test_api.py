"""The package's functions against their oracles: the published
Gander-Golub-Strebel fit, laspy's arrays, the binary's messages and outputs,
the twin's truth."""

import json

import numpy as np
import pytest

import tunnelrecon
from conftest import cli

# Gander, Golub and Strebel (1994), BIT 34, 558-578: eight points and their
# orthogonal-distance ellipse, centre (2.6996, 3.8160), a 6.5187, b 3.0319,
# rotation 0.3596 rad (crates/geometry/src/odf.rs, crates/cli/tests/profile.rs)
GGS = np.array([[1, 7], [2, 6], [5, 8], [7, 7], [9, 5], [3, 7], [6, 2], [8, 4]], dtype=float)


def test_fit_ellipse_gives_the_published_gander_golub_strebel_values():
    f = tunnelrecon.fit_ellipse(GGS)
    assert f["method"] == "orthogonal" and f["n_points"] == 8
    assert abs(f["x0_m"] - 2.6996) < 1e-3 and abs(f["y0_m"] - 3.8160) < 1e-3
    assert abs(f["a_m"] - 6.5187) < 1e-3 and abs(f["b_m"] - 3.0319) < 1e-3
    assert abs(f["phi_rad"] - 0.3596) < 1e-3
    assert f["center_world"] is None
    # a list of pairs works too, and gives the same fit
    assert tunnelrecon.fit_ellipse(GGS.tolist()) == f


def test_fit_ellipse_equals_the_fit_ellipse_command(tmp_path):
    csv = tmp_path / "ggs.csv"
    csv.write_text("x,y\n" + "".join(f"{x:g},{y:g}\n" for x, y in GGS))
    _, out, _ = cli("fit-ellipse", csv)
    assert tunnelrecon.fit_ellipse(GGS) == json.loads(out)
    # the robust fit of many points, with a sector, and the plain fit
    t = np.linspace(-0.3, np.pi + 0.3, 400)
    rng = np.random.default_rng(7)
    pts = np.c_[5.1 * np.cos(t) + 0.2, 5.2 * np.sin(t) - 0.1] + rng.normal(0, 0.003, (400, 2))
    csv.write_text("x,y\n" + "".join(f"{x!r},{y!r}\n" for x, y in pts.tolist()))
    for extra, kw in [([], {}), (["--sector=-10,190"], {"sector_deg": (-10, 190)}), (["--plain"], {"plain": True})]:
        _, out, _ = cli("fit-ellipse", csv, *extra)
        assert tunnelrecon.fit_ellipse(pts, **kw) == json.loads(out), extra


def test_bad_points_raise_bad_input_with_the_commands_message(tmp_path):
    line = np.c_[np.arange(6.0), np.arange(6.0)]
    csv = tmp_path / "line.csv"
    csv.write_text("x,y\n" + "".join(f"{x:g},{y:g}\n" for x, y in line))
    code, _, err = cli("fit-ellipse", csv, check=False)
    assert code == 2
    with pytest.raises(tunnelrecon.BadInputError) as e:
        tunnelrecon.fit_ellipse(line)
    # the command names its file first; the fit's own message follows
    assert "collinear" in str(e.value) and err.strip().endswith(str(e.value)), (err, str(e.value))
    assert isinstance(e.value, ValueError)
    with pytest.raises(tunnelrecon.BadInputError, match=r"an \(N, 2\) array"):
        tunnelrecon.fit_ellipse(np.zeros((5, 3)))
    with pytest.raises(tunnelrecon.BadInputError, match="row 2 is not finite"):
        tunnelrecon.fit_ellipse(np.array([[0, 1], [1, 0], [np.nan, 0], [0, -1], [-1, 0]]))


def test_read_cloud_equals_laspy_exactly(small):
    laspy = pytest.importorskip("laspy")
    sim, run = small
    for f in [sim / "cloud" / "block-00.laz", run / "clouds" / "block-00.laz", run / "clouds" / "lw-cam01-b00.laz"]:
        c = tunnelrecon.read_cloud(f)
        las = laspy.read(f)
        assert len(c["x"]) == len(las.points) > 1000, f
        for k in "xyz":
            a, b = c[k], np.asarray(las[k], dtype=np.float64)
            assert a.dtype == np.float64 and np.array_equal(a, b), (f, k, np.abs(a - b).max())
        assert c["intensity"].dtype == np.uint16
        assert np.array_equal(c["intensity"], np.asarray(las.intensity)), f


def test_bad_files_raise_with_the_binarys_message(tmp_path, small):
    sim, run = small
    bad = tmp_path / "cut.laz"
    bad.write_bytes((sim / "cloud" / "block-00.laz").read_bytes()[:5000])
    code, _, err = cli("sor", bad, tmp_path / "o.laz", check=False)
    assert code == 2
    with pytest.raises(tunnelrecon.BadInputError) as e:
        tunnelrecon.read_cloud(bad)
    assert err.strip() == f"error: {e.value}", (err, str(e.value))
    assert not (tmp_path / "o.laz").exists()
    # survey.toml with an unknown key: the binary's line, word for word
    toml = tmp_path / "survey.toml"
    toml.write_text((sim / "survey.toml").read_text().replace("[output]", "[output]\nformatt = 1", 1))
    code, _, err = cli("profile", toml, "--out", tmp_path / "p", check=False)
    assert code == 2
    with pytest.raises(tunnelrecon.BadInputError) as e:
        tunnelrecon.profile(toml, tmp_path / "p")
    assert err.strip() == f"error: {e.value}" and "formatt" in err, (err, str(e.value))
    assert not (tmp_path / "p").exists()
    # a run folder without the stage a reader needs
    with pytest.raises(tunnelrecon.BadInputError, match="calibrate"):
        tunnelrecon.load_record(tmp_path, "sensor", "lw-cam01-b00")


def test_map_pixels_is_what_measure_maps_and_within_mm_of_the_truth(tmp_path, small):
    sim, run = small
    truth = json.loads((sim / "truth" / "truth.json").read_text())
    image = "lw-cam01-b00"
    # the oracle of the code path: measure's own world points of the same pixels
    pixels_csv = sim / "truth" / "pixels" / f"{image}.csv"
    cli("measure", "--run", run, "--image", image, "--pixels", pixels_csv, "--out", tmp_path / "m")
    rows = [l.split(",") for l in pixels_csv.read_text().splitlines()[2:]]
    px = np.array([[float(r[1]), float(r[2])] for r in rows])
    w = tunnelrecon.map_pixels(run, image, px)
    assert w.shape == (len(px), 3)
    gj = json.loads((tmp_path / "m" / "polylines.geojson").read_text())
    measured = [p for f in gj["features"] for p in f["geometry"]["coordinates"]]
    assert np.array_equal(np.array(measured), w), np.abs(np.array(measured) - w).max()
    # the twin's truth: its check pixels, every image (the calibration's
    # error, README: medians 4-5 mm, p95 6-10 mm on this preset)
    errs = []
    for im in sorted({c["image"] for c in truth["check_pixels"]}):
        cps = [c for c in truth["check_pixels"] if c["image"] == im]
        got = tunnelrecon.map_pixels(run, im, [[c["image_row"], c["image_col"]] for c in cps])
        errs.append(np.linalg.norm(got - np.array([c["world"] for c in cps]), axis=1))
    e = np.concatenate(errs) * 1e3
    assert len(e) > 100 and np.isfinite(e).all()
    assert np.median(e) < 10.0 and np.percentile(e, 95) < 20.0, (np.median(e), np.percentile(e, 95))
    # outside the image: NaN rows; an image not in the run: bad input naming it
    out = tunnelrecon.map_pixels(run, image, [[-1.0, 0.0], [0.0, 1e9], [np.nan, 0.0]])
    assert np.isnan(out).all()
    with pytest.raises(tunnelrecon.BadInputError, match="no-such-image"):
        tunnelrecon.map_pixels(run, "no-such-image", [[0.0, 0.0]])


def test_the_readers_give_the_run_folders_records(small):
    sim, run = small
    s = tunnelrecon.sections(run)
    lines = (run / "sections.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(s["a_m"]) == len(lines) - 1 > 0
    col = {k: [r.split(",")[i] for r in lines[1:]] for i, k in enumerate(header)}
    # sections.csv prints the record's values rounded: the arrays are the record's
    prof = json.loads((run / "profile.json").read_text())
    assert np.array_equal(s["a_m"], [x["a_m"] for x in prof["sections"]])
    assert s["center_world"].shape == (len(lines) - 1, 3)
    assert [int(x) for x in col["block"]] == s["block"].tolist()
    sens = tunnelrecon.sensors(run)
    assert sorted(sens) == sorted(p.stem for p in (run / "sensors").glob("*.json"))
    for k, v in sens.items():
        assert v == json.loads((run / "sensors" / f"{k}.json").read_text())
    cmp = tunnelrecon.compare(run)
    assert list(cmp) == [0]
    assert cmp[0] == json.loads((run / "compare" / "block-00.json").read_text())
    assert tunnelrecon.load_record(run, "stage", "report")["outputs"] == ["report.html"]


def test_profile_and_calibrate_equal_the_binarys(tmp_path, small):
    sim, run = small
    out = tmp_path / "run"
    rec = tunnelrecon.profile(sim / "survey.toml", out)
    for f in ["profile.json", "sections.csv", "blocks.csv"]:
        assert (out / f).read_bytes() == (run / f).read_bytes(), f
    assert rec["sections"] == json.loads((run / "profile.json").read_text())["sections"]
    cal = tunnelrecon.calibrate(sim / "survey.toml", out, image="rc-cam02-b00")
    assert list(cal) == ["rc-cam02-b00"]
    want = json.loads((run / "sensors" / "rc-cam02-b00.json").read_text())
    got = cal["rc-cam02-b00"]
    for d in (want, got):
        d.pop("time_ms")
    assert got == want


def test_the_plan_has_the_cracks_stage_only_when_the_survey_enables_it(small):
    from tunnelrecon import _native

    sim, _ = small
    plain = json.loads(_native.run_plan(str(sim / "survey.toml")))
    assert "cracks" not in plain["stages"]
    on = sim / "survey-cracks.toml"
    on.write_text((sim / "survey.toml").read_text() + "\n[cracks]\nenabled = true\n")
    try:
        stages = json.loads(_native.run_plan(str(on)))["stages"]
    finally:
        on.unlink()
    assert stages[-2:] == ["cracks", "report"], stages
