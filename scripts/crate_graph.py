#!/usr/bin/env python3
"""The workspace's crate graph and line counts, from `cargo metadata` and the sources.

    scripts/crate_graph.py            # one line per crate: src lines, what it depends on

"src lines" counts every line of src/**/*.rs; "code" leaves out the unit-test
modules (from a `#[cfg(test)]` line to the end of its file, where this
workspace keeps them).

Only the workspace's own library crates are listed as dependencies (not
crates.io ones, not dev-dependencies), from the bottom of the graph up.
"""
import json
import subprocess
import sys
from pathlib import Path


def main():
    meta = json.loads(subprocess.check_output(["cargo", "metadata", "--format-version", "1", "--no-deps"]))
    members = {p["name"]: p for p in meta["packages"]}
    deps = {
        n: sorted(d["name"] for d in p["dependencies"] if d["name"] in members and d.get("kind") is None)
        for n, p in members.items()
    }
    order, seen = [], set()

    def visit(n):
        if n in seen:
            return
        seen.add(n)
        for d in deps[n]:
            visit(d)
        order.append(n)

    for n in sorted(members):
        visit(n)
    short = lambda n: n.removeprefix("tunnelrecon-") if n != "tunnelrecon" else "cli"
    for n in order:
        src = Path(members[n]["manifest_path"]).parent / "src"
        files = [f.read_text().splitlines() for f in src.rglob("*.rs")]
        lines = sum(len(f) for f in files)
        code = sum(next((i for i, l in enumerate(f) if l.strip() == "#[cfg(test)]"), len(f)) for f in files)
        print(f"{short(n):12} {lines:6} src lines {code:6} code  -> {', '.join(short(d) for d in deps[n]) or '-'}")


if __name__ == "__main__":
    sys.exit(main())
