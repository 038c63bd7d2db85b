#!/usr/bin/env python3
"""Compare two tunnelrecon output trees: the behaviour-preserving check of a refactor.

    scripts/same_results.py BASE_DIR NEW_DIR [--report-out FILE]

Every file of BASE_DIR must be in NEW_DIR (new files are allowed and listed):
- clouds (.laz/.las/.ply/.xyz), rasters (.tif/.png), figures (.svg), GeoJSON
  geometry: the same bytes;
- JSON: every value of BASE at the same place in NEW (new keys allowed), exactly,
  except timings (keys named time_ms, seconds, elapsed_s) and the stage
  records' settings hash;
- CSV: the same rows, and in each row every BASE column with the same text
  (new columns allowed), except timing columns;
- report.html: the same text but for when it was generated and the stages'
  settings hashes;
- text files compare with each tree's absolute root path replaced;
- the demo's printed table (a .txt beside the trees, given with --table BASE NEW):
  the same lines with the timings in parentheses removed.
Exits 1 with one line per difference, 0 when everything matches.
"""
import csv
import io
import json
import re
import sys
from pathlib import Path

# change.json: `orthos[].registration_s` and `cracks.time_s` are wall times too
TIMING_KEYS = {"time_ms", "seconds", "elapsed_s", "generated", "registration_s", "time_s"}
BYTE_SUFFIXES = {".laz", ".las", ".ply", ".xyz", ".tif", ".tiff", ".png", ".svg", ".toml"}


def json_diff(a, b, where, out, stage_record):
    if isinstance(a, dict):
        if not isinstance(b, dict):
            out.append(f"{where}: was an object, now {type(b).__name__}")
            return
        for k, v in a.items():
            if k in TIMING_KEYS or (stage_record and k == "settings"):
                continue
            if k not in b:
                out.append(f"{where}.{k}: missing")
                continue
            json_diff(v, b[k], f"{where}.{k}", out, stage_record)
    elif isinstance(a, list):
        if not isinstance(b, list) or len(a) != len(b):
            out.append(f"{where}: list of {len(a)} became {len(b) if isinstance(b, list) else type(b).__name__}")
            return
        for i, (x, y) in enumerate(zip(a, b)):
            json_diff(x, y, f"{where}[{i}]", out, stage_record)
    else:
        if a != b and not (isinstance(a, float) and isinstance(b, float) and a != a and b != b):
            out.append(f"{where}: {a!r} -> {b!r}")


def rows(text):
    """CSV rows by column name; a row with more fields than its header (an
    unquoted comma in its last column, as the notes of widths.csv had before
    free text was quoted) has its extra fields joined back to the last."""
    r = csv.DictReader(io.StringIO(text))
    out = []
    for row in r:
        extra = row.pop(None, None)
        if extra and r.fieldnames:
            last = r.fieldnames[-1]
            row[last] = ",".join([row[last]] + extra)
        out.append(row)
    return out


def csv_diff(a_text, b_text, where, out):
    ra, rb = rows(a_text), rows(b_text)
    if len(ra) != len(rb):
        out.append(f"{where}: {len(ra)} rows became {len(rb)}")
        return
    for i, (x, y) in enumerate(zip(ra, rb)):
        for k, v in x.items():
            if k in TIMING_KEYS:
                continue
            if k not in y:
                out.append(f"{where} row {i}: column {k} missing")
            elif y[k] != v:
                out.append(f"{where} row {i} {k}: {v!r} -> {y[k]!r}")


GENERATED = re.compile(r"generated \d{4}-\d\d-\d\d \d\d:\d\d:\d\d UTC")
SETTINGS_HASH = re.compile(r">[0-9a-f]{16}<")


def html_lines(text):
    text = SETTINGS_HASH.sub("><hash><", GENERATED.sub("generated <time>", text))
    return text.split(">")


def text(path, root):
    """A text file with its tree's absolute root replaced, so that two trees in
    different folders compare (sensor files hold absolute image paths)."""
    return path.read_text().replace(str(root.resolve()), "<ROOT>")


def compare_trees(base, new):
    out, added = [], []
    base_files = sorted(p.relative_to(base) for p in base.rglob("*") if p.is_file())
    new_files = {p.relative_to(new) for p in new.rglob("*") if p.is_file()}
    for rel in base_files:
        a, b = base / rel, new / rel
        if rel not in new_files:
            out.append(f"{rel}: missing")
            continue
        suffix = rel.suffix.lower()
        if suffix == ".json" or suffix == ".geojson":
            try:
                ja, jb = json.loads(text(a, base)), json.loads(text(b, new))
            except json.JSONDecodeError as e:
                out.append(f"{rel}: not JSON ({e})")
                continue
            json_diff(ja, jb, str(rel), out, rel.parts[-2:-1] == (".stages",))
        elif suffix == ".csv":
            csv_diff(text(a, base), text(b, new), str(rel), out)
        elif suffix == ".html":
            la, lb = html_lines(text(a, base)), html_lines(text(b, new))
            if la != lb:
                n = next((i for i, (x, y) in enumerate(zip(la, lb)) if x != y), min(len(la), len(lb)))
                out.append(f"{rel}: differs at element {n}: {la[n][:80]!r} -> {lb[n][:80]!r}" if n < min(len(la), len(lb)) else f"{rel}: {len(la)} elements became {len(lb)}")
        else:
            if a.read_bytes() != b.read_bytes():
                out.append(f"{rel}: bytes differ ({a.stat().st_size} / {b.stat().st_size} bytes)")
    added = sorted(str(p) for p in new_files - set(base_files))
    return out, added


TIMING = re.compile(r"\(\d+(\.\d+)? m?s\)|\d+(\.\d+)? s (simulating|running every stage)|time for \d+ images +\d+ ms")


def table_diff(a_text, b_text, out):
    la = [TIMING.sub("", l).rstrip() for l in a_text.splitlines()]
    lb = [TIMING.sub("", l).rstrip() for l in b_text.splitlines()]
    # the first line names the output folders, which differ by design
    la, lb = la[2:], lb[2:]
    for i, (x, y) in enumerate(zip(la, lb)):
        if re.sub(r"\s+", " ", x) != re.sub(r"\s+", " ", y):
            out.append(f"demo table line {i + 3}: {x.strip()!r} -> {y.strip()!r}")
    if len(la) != len(lb):
        out.append(f"demo table: {len(la)} lines became {len(lb)}")


def main(argv):
    args = argv[1:]
    table = None
    if "--table" in args:
        i = args.index("--table")
        table = (Path(args[i + 1]), Path(args[i + 2]))
        del args[i : i + 3]
    if len(args) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    base, new = Path(args[0]), Path(args[1])
    for d in (base, new):
        if not d.is_dir():
            print(f"{d}: not a folder", file=sys.stderr)
            return 2
    diffs, added = compare_trees(base, new)
    if table:
        table_diff(table[0].read_text(), table[1].read_text(), diffs)
    n = sum(1 for p in base.rglob("*") if p.is_file())
    for a in added:
        print(f"new file (allowed): {a}")
    for d in diffs:
        print(f"DIFF {d}")
    print(f"{n} files compared, {len(diffs)} differences, {len(added)} new files")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
