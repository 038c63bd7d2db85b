#!/usr/bin/env python3
"""Benchmark of tunnelrecon.dask.run (not a test): on a 4-block twin, Dask with
2 workers against 1 worker (the speedup), and Dask with 1 worker against the
CLI's `run` (the overhead). Every worker and the CLI run single-threaded
(RAYON_NUM_THREADS=1), so that a worker is a core; cluster start-up is not
timed. Each timing is a fresh output folder.

    target/pyenv/bin/python scripts/bench-dask.py [--blocks 4] [--lines 1000] [--repeat 1] [--work DIR]

Needs the package installed (scripts/check-python.sh) and the binary
(target/release/tunnelrecon, or TUNNELRECON_BIN).
"""
import argparse
import os
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

os.environ["RAYON_NUM_THREADS"] = "1"  # before any worker process starts

REPO = Path(__file__).resolve().parents[1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--blocks", type=int, default=4)
    ap.add_argument("--lines", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--work", type=Path, default=REPO / "target" / "bench-dask")
    a = ap.parse_args()
    import tunnelrecon.dask
    from distributed import Client, LocalCluster, get_task_stream

    binary = os.environ.get("TUNNELRECON_BIN", str(REPO / "target" / "release" / "tunnelrecon"))
    sim = a.work / "sim"
    shutil.rmtree(a.work, ignore_errors=True)
    subprocess.run([binary, "-q", "simulate", "--preset", "small", "--blocks", str(a.blocks),
                    "--lines", str(a.lines), "--out", str(sim)], check=True)
    survey = sim / "survey.toml"

    def fresh(name):
        d = a.work / name
        shutil.rmtree(d, ignore_errors=True)
        return d

    times = {"cli": [], "dask-1": [], "dask-2": []}
    stages = {}
    tasks_1 = []
    spans = {}
    for _ in range(a.repeat):
        out = fresh("cli")
        t = time.perf_counter()
        subprocess.run([binary, "-q", "run", str(survey), "--out", str(out)], check=True)
        times["cli"].append(time.perf_counter() - t)
        for n in (1, 2):
            with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None) as c, \
                    Client(c) as client:
                out = fresh(f"dask-{n}")
                with get_task_stream(client) as ts:
                    t = time.perf_counter()
                    r = tunnelrecon.dask.run(survey, out, client)
                    times[f"dask-{n}"].append(time.perf_counter() - t)
                stages[f"dask-{n}"] = {x["stage"]: x["seconds"] for x in r}
                if n == 1:
                    tasks_1 = [(x["key"], sum(ss["stop"] - ss["start"] for ss in x["startstops"]
                                              if ss["action"] == "compute")) for x in ts.data]
                else:
                    spans = {x["key"]: [(ss["start"], ss["stop"]) for ss in x["startstops"]
                                        if ss["action"] == "compute"] for x in ts.data}
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"twin: small preset, {a.blocks} blocks x 4 images of 2048 x {a.lines}; {os.cpu_count()} cores; "
          f"{a.repeat} run(s) each, median wall time (s), single-threaded workers")
    for k, v in times.items():
        print(f"  {k:7s} {med[k]:7.1f} s   ({', '.join(f'{x:.1f}' for x in v)})")
    print(f"  speedup 2 workers vs 1: {med['dask-1'] / med['dask-2']:.2f}x")
    print(f"  Dask (1 worker) overhead vs the CLI run: {100 * (med['dask-1'] / med['cli'] - 1):+.1f} %")
    print("  per stage (s, last run): " + "; ".join(
        f"{k}: " + ", ".join(f"{st} {v:.1f}" for st, v in d.items()) for k, d in stages.items()))
    # what 2 workers could give, from the 1-worker run's task times: each
    # stage's tasks spread over 2 workers (longest first), the stages in turn
    # (a model of the schedule, not a measurement: on a machine whose cores
    # are shared the measured 2-worker time is what counts)
    by_stage = {}
    for k, sec in tasks_1:
        st = k.split("-")[1]
        by_stage.setdefault(st, []).append(sec)
    bound = 0.0
    for st, secs in by_stage.items():
        loads = [0.0, 0.0]
        for x in sorted(secs, reverse=True):
            loads[loads.index(min(loads))] += x
        bound += max(loads)
    serial = sum(sec for _, sec in tasks_1)
    print(f"  1-worker task time {serial:.1f} s; the same tasks on 2 free cores, stage by stage "
          f"(a barrier after each): {bound:.1f} s (a {serial / bound:.2f}x schedule)")
    # the same tasks on 2 free cores as tunnelrecon.dask.graph orders them:
    # by dependency, the earlier submitted first among the ready ones
    dep = dep_schedule(survey, tasks_1, 2)
    print(f"  the same tasks on 2 free cores by the graph's dependencies (no barrier): {dep:.1f} s "
          f"(a {serial / dep:.2f}x schedule; 2 workers measured {med['dask-2']:.1f} s)")
    # the measured 2-worker run: the stages' spans (their work tasks' first
    # start and last end, from the first task's start; not the checks and
    # the gathers), overlapping where no barrier holds
    t0 = min(a for v in spans.values() for a, _ in v)
    span = {}
    for k, v in spans.items():
        st = k.split("-")[1]
        if k.rsplit("-", 2)[1] in ("check", "gather") or st in ("plan", "prepare"):
            continue
        for a_, b_ in v:
            lo, hi = span.get(st, (a_, b_))
            span[st] = (min(lo, a_), max(hi, b_))
    busy = sum(b_ - a_ for v in spans.values() for a_, b_ in v)
    print(f"  2 workers: task time {busy:.1f} s against 1 worker's {serial:.1f} s (x{busy / serial:.2f}: "
          f"what running two at once costs each task on this machine)")
    print("  2 workers, stage spans (s from the first task): " + ", ".join(
        f"{st} {lo - t0:.1f}-{hi - t0:.1f}" for st, (lo, hi) in sorted(span.items(), key=lambda x: x[1])))


def dep_schedule(survey, tasks_1, n):
    """The makespan of the 1-worker run's tasks on `n` free workers, each
    task started when its dependencies have ended, the earliest submitted of
    the ready ones first (Dask's order): a model, not a measurement."""
    import json
    import tunnelrecon
    import tunnelrecon.dask

    plan = json.loads(tunnelrecon._native.run_plan(str(survey)))
    g = tunnelrecon.dask.graph(plan, str(survey), "", False, lambda *p: "-".join(["tunnelrecon", *map(str, p)]))
    dur = {}
    for k, sec in tasks_1:
        dur[k.rsplit("-", 1)[0]] = dur.get(k.rsplit("-", 1)[0], 0.0) + sec
    before = sum(v for k, v in dur.items() if k in ("tunnelrecon-plan", "tunnelrecon-prepare"))
    pending = [(k, [a for a in args if isinstance(a, tunnelrecon.dask.Dep)]) for k, _, args in g]
    fin, free = {}, [before] * n
    while pending:
        w = free.index(min(free))
        cands = [(i, max([fin[d] for d in deps], default=0.0))
                 for i, (_, deps) in enumerate(pending) if all(d in fin for d in deps)]
        now = [c for c in cands if c[1] <= free[w]]
        i, ready_at = now[0] if now else min(cands, key=lambda c: c[1])
        k, _ = pending.pop(i)
        fin[k] = max(free[w], ready_at) + dur.get(k, 0.0)
        free[w] = fin[k]
    return max(fin.values())


if __name__ == "__main__":
    sys.exit(main())
