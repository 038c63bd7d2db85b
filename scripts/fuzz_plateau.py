#!/usr/bin/env python3
"""Coverage over a libFuzzer run, to show (or refute) a plateau.

Reads target/fuzz-logs/<target>.log (written by scripts/fuzz-all.sh) and
prints, per target: executions, run time, the edge coverage at 1/3, 2/3 and
the end of the run, and when the last new edge was found (as a fraction of
the run's executions; libFuzzer's rate is steady, so executions are time).
Usage: scripts/fuzz_plateau.py [TARGET...]   (default: every log present)
"""
import pathlib
import re
import sys

LINE = re.compile(r"^#(\d+)\s+\S+\s+cov: (\d+) .*?exec/s: (\d+)")


def summary(log: pathlib.Path):
    pts = []
    for line in log.read_text(errors="replace").splitlines():
        m = LINE.match(line)
        if m:
            pts.append(tuple(int(g) for g in m.groups()))
    if not pts:
        return None
    end, cov_end, rate = pts[-1]

    def cov_at(frac):
        c = pts[0][1]
        for n, cov, _ in pts:
            if n > frac * end:
                break
            c = cov
        return c

    last_new = max((n for (n, cov, _), prev in zip(pts[1:], pts) if cov > prev[1]), default=0)
    crashed = "SUMMARY: " in log.read_text(errors="replace")  # libFuzzer or a sanitizer
    return end, end / max(rate, 1), cov_at(1 / 3), cov_at(2 / 3), cov_end, last_new / end, crashed


def main():
    logs = pathlib.Path(__file__).resolve().parent.parent / "target" / "fuzz-logs"
    names = sys.argv[1:] or sorted(p.stem for p in logs.glob("*.log"))
    print(f"{'target':<12} {'execs':>10} {'time_s':>7} {'cov@1/3':>8} {'cov@2/3':>8} {'cov_end':>8} {'last_new':>9} finding")
    for t in names:
        s = summary(logs / f"{t}.log")
        if s is None:
            print(f"{t:<12} no coverage lines")
            continue
        end, secs, c1, c2, ce, ln, crashed = s
        print(f"{t:<12} {end:>10} {secs:>7.0f} {c1:>8} {c2:>8} {ce:>8} {ln:>9.2f} {'CRASH' if crashed else 'none'}")


if __name__ == "__main__":
    main()
