"""The browser check of `tunnelrecon view` (scripts/check-view.sh runs it).

The measurement's oracle: the test sets the view itself (ortho point
(x0, y0) at the canvas' top left, s = 1 screen px per ortho px), so a click
at canvas offset (X, Y) is, by the documented convention, the pixel
(row, col) = (y0 + Y - 0.5, x0 + X - 0.5). The test checks that the app
measured exactly those pixels, then runs `tunnelrecon measure --ortho 0` on
them (the CLI path: CSV in, polylines.geojson out) and compares the
lengths (<= 0.1 mm). The two pixels share a row, so the length is also
known without tunnelrecon: the developed ortho's columns are the chainage
at the sidecar's resolution, and on the straight block a chainage step is a
3D step of the same length.
"""
import json, os, subprocess, sys, time, io
from pathlib import Path
from playwright.sync_api import sync_playwright
from PIL import Image, ImageStat

bin_, out = sys.argv[1], Path(sys.argv[2])
run = out / "run"
passed = failed = 0


def check(name, ok, detail=""):
    global passed, failed
    print(("ok   " if ok else "FAIL ") + name + (f" ({detail})" if detail else ""), flush=True)
    passed, failed = passed + bool(ok), failed + (not ok)


def serve():
    p = subprocess.Popen([bin_, "-q", "view", str(run), "--port", "0"], stdout=subprocess.PIPE, text=True)
    url = p.stdout.readline().strip()
    assert url.startswith("http://127.0.0.1:"), url
    return p, url


def not_blank(png_bytes, path):
    """Not one flat colour: many grey levels and a real spread of them."""
    im = Image.open(io.BytesIO(png_bytes)).convert("L")
    im.save(path)
    stat = ImageStat.Stat(im)
    levels = len(im.getcolors(256) or [])
    return levels > 30 and stat.stddev[0] > 8, f"{levels} grey levels, std {stat.stddev[0]:.1f}; {path}"


def wait_tiles(page):
    page.wait_for_function(
        "() => { const c = document.getElementById('ortho-canvas'); return c.dataset.tilesWanted > 0 && c.dataset.tilesShown === c.dataset.tilesWanted; }",
        timeout=60000,
    )
    return int(page.eval_on_selector("#ortho-canvas", "c => c.dataset.level"))


servers = []


def serve_tracked():
    p, u = serve()
    servers.append(p)
    return p, u


import atexit
atexit.register(lambda: [p.kill() for p in servers if p.poll() is None])
srv, url = serve_tracked()
outside = []
tile_levels = set()
with sync_playwright() as pw:
    browser = pw.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-dev-shm-usage"])
    page = browser.new_page(viewport={"width": 1400, "height": 900})
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith(url.rstrip("/")) else None)
    page.on("response", lambda r: tile_levels.add(int(r.url.split("/tiles/")[1].split("/")[0])) if "/tiles/" in r.url and r.status == 200 else None)
    t0 = time.time()
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=30000)
    check("the app opens on the run", "small preset" in page.inner_text("#run-name"), page.inner_text("#run-name"))
    check("the overview draws the axis and the accuracy table", page.locator("#plan polyline").count() == 1 and page.locator("#accuracy tr").count() > 5)
    page.click("button[data-tab='ortho']")
    z_fit = wait_tiles(page)
    # the fitted view shows the whole ortho with black margins: judge the drawn part
    shot = Image.open(io.BytesIO(page.locator("#ortho-canvas").screenshot())).convert("L")
    bbox = shot.point(lambda v: 255 if v > 0 else 0).getbbox()
    crop = io.BytesIO()
    shot.crop(bbox).save(crop, "PNG")
    ok, d = not_blank(crop.getvalue(), out / "ortho-whole.png")
    check(f"ortho tiles render at level {z_fit} (the whole block)", ok, d)
    # the time is the bench's (scripts/bench-view.sh), not a pass criterion here
    print(f"info first paint of the whole ortho: {time.time() - t0:.2f} s (cold pyramid)")
    info = page.evaluate("() => window.tr.run.blocks[0].ortho")
    w, h = info["width_px"], info["height_px"]
    x0, y0 = w // 2 - 450, h // 2 - 300
    page.evaluate(f"() => window.tr.ortho.setView({x0}, {y0}, 1)")
    z1 = wait_tiles(page)
    ok, d = not_blank(page.locator("#ortho-canvas").screenshot(), out / "ortho-level0.png")
    check(f"ortho tiles render at level {z1} (1 screen px per ortho px)", ok and z1 == 0 and z_fit > 0, d)
    check("tiles of two zoom levels were served", {0, z_fit} <= tile_levels, str(sorted(tile_levels)))
    # a length between two known pixels, clicked
    page.click("button[data-tool='length']")
    # the canvas' content box on the page (offsetX counts from inside its border)
    bx, by = page.eval_on_selector("#ortho-canvas", "c => { const r = c.getBoundingClientRect(); return [r.left + c.clientLeft, r.top + c.clientTop]; }")
    check("the canvas sits at whole pixels (the clicks' oracle needs it)", bx == int(bx) and by == int(by), f"{bx}, {by}")
    clicks = [(200, 300), (700, 300)]
    want = [[y0 + Y - 0.5, x0 + X - 0.5] for X, Y in clicks]
    for X, Y in clicks:
        page.mouse.click(bx + X, by + Y)
    page.keyboard.press("Enter")
    page.wait_for_selector("#result[data-length-m]", timeout=10000)
    m = page.evaluate("() => window.tr.lastMeasure")
    got = [p["pixel"] for p in m["points"]]
    check("the app measured the clicked pixels", all(abs(g[k] - wt[k]) < 1e-9 for g, wt in zip(got, want) for k in range(2)), f"{got} vs {want}")
    csv = out / "click.csv"
    csv.write_text("id,image_row,image_col,polyline\n" + "".join(f"p{k},{r},{c},L\n" for k, (r, c) in enumerate(want)))
    subprocess.run([bin_, "-q", "measure", "--run", str(run), "--ortho", "0", "--pixels", str(csv), "--out", str(out / "click")], check=True)
    cmd = json.loads((out / "click/polylines.geojson").read_text())["features"][0]["properties"]["length_m"]
    res = json.loads((run / "ortho/block-00.json").read_text())["resolution_m"]
    analytic = (want[1][1] - want[0][1]) * res
    shown = float(page.get_attribute("#result", "data-length-m"))
    check("clicked length equals measure's within 0.1 mm", abs(shown - cmd) < 1e-4, f"{shown * 1e3:.4f} vs {cmd * 1e3:.4f} mm")
    check("and the chainage step it spans within 0.1 mm", abs(shown - analytic) < 1e-4, f"{shown * 1e3:.4f} vs {analytic * 1e3:.4f} mm")
    check("the length shows its uncertainty from the calibration", "±" in page.inner_text("#result .length"), page.inner_text("#result .length"))
    # an annotation, then a restart
    page.click("button[data-tool='annotate']")
    page.select_option("#ann-shape", "line")
    page.select_option("#ann-class", "spall")
    page.fill("#ann-note", "check-view note")
    for X, Y in [(300, 200), (400, 260)]:
        page.mouse.click(bx + X, by + Y)
    page.keyboard.press("Enter")
    page.wait_for_function("() => document.getElementById('result').textContent.includes('saved')", timeout=10000)
    srv.terminate()
    srv.wait()
    srv, url = serve_tracked()
    page.goto(url)
    page.wait_for_selector("body[data-ready='1']", timeout=30000)
    page.click("button[data-tab='annotations']")
    page.wait_for_selector("#ann-table td", timeout=10000)
    check("the annotation survives a restart of the server", "check-view note" in page.inner_text("#ann-table"))
    disk = json.loads((run / "annotations.geojson").read_text())
    check("annotations.geojson holds it in 3D world coordinates", any(f["properties"]["note"] == "check-view note" and len(f["geometry"]["coordinates"][0]) == 3 for f in disk["features"]))
    page.click("button[data-tab='cloud']")
    page.wait_for_function("() => /points/.test(document.getElementById('cloud-status').textContent)", timeout=60000)
    check("the 3D cloud loads", "points" in page.inner_text("#cloud-status"), page.inner_text("#cloud-status"))
    page.screenshot(path=str(out / "view.png"))
    browser.close()
srv.terminate()
srv.wait()
check("nothing was loaded from outside the server", not outside, str(outside[:3]))
print(f"{passed} passed, {failed} failed")
sys.exit(1 if failed else 0)
