"""Tile and first-paint timings of `tunnelrecon view` (scripts/bench-view.sh).

cold: RUN/view-cache removed and the server restarted before the series;
warm: the same requests again (the pyramid cached, the TIFF in the page
cache). With the ortho stage's overview (ortho/overview/block-00.tif), the
levels from 4 up are built from it, not from the TIFF; the last part times
the cold first paint with and without it (argv[3] rounds, default 3). Level 0 tiles are read from the TIFF's own tiles each time they are
not cached; a level above is built from the four below it, so the first
request of the top level builds the pyramid under it.
"""
import http.client, json, random, shutil, subprocess, sys, time
from pathlib import Path

bin_, run = sys.argv[1], Path(sys.argv[2])


def serve():
    p = subprocess.Popen([bin_, "-q", "view", str(run), "--port", "0"], stdout=subprocess.PIPE, text=True)
    url = p.stdout.readline().strip()
    return p, int(url.split(":")[2].split("/")[0]), url


def timed(conn, path):
    t = time.perf_counter()
    conn.request("GET", path)
    r = conn.getresponse()
    r.read()
    assert r.status == 200, (path, r.status)
    return (time.perf_counter() - t) * 1e3


def p95(v):
    v = sorted(v)
    return v[min(len(v) - 1, int(round(0.95 * (len(v) - 1))))]


def series(name, conn, paths):
    ms = [timed(conn, p) for p in paths]
    print(f"{name:<44} n {len(ms):4d}  median {sorted(ms)[len(ms) // 2]:8.1f} ms  p95 {p95(ms):8.1f} ms  max {max(ms):8.1f} ms", flush=True)
    return ms


shutil.rmtree(run / "view-cache", ignore_errors=True)
srv, port, url = serve()
conn = http.client.HTTPConnection("127.0.0.1", port)
conn.request("GET", "/api/run")
info = json.loads(conn.getresponse().read())
o = info["blocks"][0]["ortho"]
w, h, top = o["width_px"], o["height_px"], o["top_level"]
print(f"block 0 ortho {w} x {h} px, {o['bit_depth']} bit, pyramid levels 0..{top}, from the overview: {o['overview_level']}..")
rng = random.Random(1)
side = lambda z: 256 << z
lvl0 = [f"/api/blocks/0/tiles/0/{rng.randrange((w + 255) // 256)}/{rng.randrange((h + 255) // 256)}.png" for _ in range(200)]
series("cold level 0 (200 random tiles)", conn, lvl0)
series("warm level 0 (the same, cached)", conn, lvl0)
t = timed(conn, f"/api/blocks/0/tiles/{top}/0/0.png")
what = "from the overview" if o["overview_level"] is not None else "builds the pyramid below it"
print(f"{'cold top tile (' + what + ')':<44} {t:8.1f} ms")
levels = []
for z in range(1, top + 1):
    nx, ny = (w + side(z) - 1) // side(z), (h + side(z) - 1) // side(z)
    levels += [f"/api/blocks/0/tiles/{z}/{x}/{y}.png" for x in range(nx) for y in range(ny)]
rng.shuffle(levels)
# (with the overview the top tile built only the levels from 4 up: the
# first pass builds the rest, the second is warm)
series("levels 1..top, every tile, first request", conn, levels)
series("warm levels 1..top (every tile)", conn, levels)
srv.terminate(); srv.wait()

# a cold pyramid, level by level from the top, as a user zooming in sees it
shutil.rmtree(run / "view-cache", ignore_errors=True)
srv, port, url = serve()
conn = http.client.HTTPConnection("127.0.0.1", port)
for z in range(top, -1, -1):
    nx, ny = (w + side(z) - 1) // side(z), (h + side(z) - 1) // side(z)
    view = [f"/api/blocks/0/tiles/{z}/{x}/{y}.png" for x in range(min(nx, 4)) for y in range(min(ny, 3))]
    series(f"cold level {z} (a 4 x 3 tile view, from the top)", conn, view)
srv.terminate(); srv.wait()

from playwright.sync_api import sync_playwright


def first_paint(label):
    srv, port, url = serve()
    conn = http.client.HTTPConnection("127.0.0.1", port)
    conn.request("GET", "/api/run")
    used = json.loads(conn.getresponse().read())["blocks"][0]["ortho"]["overview_level"]
    with sync_playwright() as pw:
        b = pw.chromium.launch(executable_path="/usr/bin/chromium", args=["--no-sandbox", "--disable-dev-shm-usage"])
        page = b.new_page(viewport={"width": 1400, "height": 900})
        t = time.perf_counter()
        page.goto(url + "#")
        page.wait_for_selector("body[data-ready='1']")
        t_overview = time.perf_counter() - t
        page.click("button[data-tab='ortho']")
        page.wait_for_function("() => { const c = document.getElementById('ortho-canvas'); return c.dataset.tilesWanted > 0 && c.dataset.tilesShown === c.dataset.tilesWanted; }", timeout=120000)
        t_ortho = time.perf_counter() - t
        b.close()
    srv.terminate(); srv.wait()
    print(f"first useful paint, {label:<34} overview {t_overview:6.2f} s, whole ortho {t_ortho:6.2f} s (overview_level {used})", flush=True)
    return t_ortho


shutil.rmtree(run / "view-cache", ignore_errors=True)
first_paint("cold pyramid")
first_paint("warm pyramid")

# the ortho stage's overview (ortho/overview/block-00.tif: levels 4.. made
# ahead) against none (moved aside: every level from the TIFF, as older
# runs), cold each time (cache removed, server restarted), alternating
ov = run / "ortho" / "overview" / "block-00.tif"
if ov.is_file():
    aside = ov.with_name(ov.name + ".aside")
    times = {"with": [], "without": []}
    for _ in range(int(sys.argv[3]) if len(sys.argv) > 3 else 3):
        for which in ("with", "without"):
            shutil.rmtree(run / "view-cache", ignore_errors=True)
            if which == "without":
                ov.rename(aside)
            try:
                times[which].append(first_paint(f"cold, {which} the overview"))
            finally:
                if which == "without":
                    aside.rename(ov)
    med = {k: sorted(v)[len(v) // 2] for k, v in times.items()}
    print(f"cold first useful paint, median of {len(times['with'])}: with the overview {med['with']:.2f} s, "
          f"without {med['without']:.2f} s, ratio without / with {med['without'] / med['with']:.2f}")
else:
    print(f"no {ov}: run `tunnelrecon view {run} --make-overviews` to compare with the overview")
