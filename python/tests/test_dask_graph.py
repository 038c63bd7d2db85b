"""The task graph of tunnelrecon.dask.run: each task depends on the tasks
whose outputs it reads and on nothing else (no barrier between stages), and a
stage's check short-circuits on the stages it reads from, as `run`'s check
made after them would answer."""

import os
import shutil

import pytest

pytest.importorskip("distributed")
import tunnelrecon.dask as td
from tunnelrecon.dask import Dep

STAGES = ["profile", "calibrate", "reconstruct", "ortho", "compare", "cracks", "report"]


def plan(blocks=4, per_block=4, cracks=True):
    images = [[f"im-b{b}-{m}", b] for b in range(blocks) for m in range(per_block)]
    return {"images": images, "blocks": list(range(blocks)),
            "stages": [s for s in STAGES if cracks or s != "cracks"]}


def deps_of(p):
    key = lambda *parts: "-".join(["tunnelrecon", *map(str, parts), "t"])
    tasks = td.graph(p, "/s/survey.toml", "/o", False, key)
    seen, deps = set(), {}
    for k, fn, args in tasks:
        d = {a for a in args if isinstance(a, Dep)}
        # submission order is a topological order: every dependency is submitted before
        assert d <= seen, (k, d - seen)
        assert k not in seen
        seen.add(k)
        name = lambda x: x.removeprefix("tunnelrecon-").removesuffix("-t")
        deps[name(k)] = {name(a) for a in d}
    return deps


@pytest.mark.parametrize("cracks", [True, False])
def test_a_task_depends_on_what_it_reads_and_on_no_stage_barrier(cracks):
    p = plan(cracks=cracks)
    g = deps_of(p)
    stages = p["stages"]
    assert g["profile-check"] == set()
    assert g["profile-all"] == {"profile-check"}
    for im, _ in p["images"]:
        assert g[f"calibrate-{im}"] == {"calibrate-check", "profile-all"}
    for b in p["blocks"]:
        mine = {f"calibrate-{im}" for im, bb in p["images"] if bb == b}
        assert len(mine) == 4
        # its images' calibrations and the profile, not the calibrate stage's gather
        assert g[f"reconstruct-block{b:02d}"] == {"reconstruct-check", "profile-all", *mine}, b
        for st in ("ortho", "compare"):
            # and its own block's reconstruct, not the reconstruct stage's
            # gather nor another block's task
            own = {f"{st}-check", "profile-all", *mine, f"reconstruct-block{b:02d}"}
            assert g[f"{st}-block{b:02d}"] == own, (st, b)
    # the checks: the checks of the stages whose outputs the stage reads
    assert g["calibrate-check"] == {"profile-check"}
    for st in ("reconstruct", "ortho", "compare"):
        assert g[f"{st}-check"] == {"profile-check", "calibrate-check"}
    assert g["report-check"] == {f"{s}-check" for s in stages if s != "report"}
    # the cracks read the orthos (their stage's record); the report every stage
    if cracks:
        assert g["cracks-check"] == {"ortho-check"}
        assert g["cracks-all"] == {"cracks-check", "ortho-gather"}
    else:
        assert "cracks-all" not in g
    assert g["report-all"] == {"report-check", *(f"{s}-gather" for s in stages if s != "report")}
    # a gather: its check, its stage's tasks, the record before it (run's order)
    for i, st in enumerate(stages):
        items = {k for k in g if k.startswith(f"{st}-") and not k.endswith(("-check", "-gather"))}
        before = {f"{stages[i - 1]}-gather"} if i else set()
        assert g[f"{st}-gather"] == {f"{st}-check", *items, *before}, st
    # no task but the cracks', the report's and the gathers' waits for a gather
    waits = {k for k, d in g.items() if any(x.endswith("-gather") for x in d)}
    assert waits == {f"{s}-gather" for s in stages[1:]} | {"report-all"} | ({"cracks-all"} if cracks else set())


def test_the_graph_has_every_task_once():
    g = deps_of(plan())
    # 7 checks, 7 gathers, profile, cracks, report, 16 calibrations, 3 x 4 block tasks
    assert len(g) == 7 + 7 + 3 + 16 + 12


def test_without_clouds_a_blocks_ortho_waits_for_its_calibrations_only():
    # [output] format = "none": no reconstruct stage in run's plan
    p = plan()
    p["stages"].remove("reconstruct")
    g = deps_of(p)
    mine = {f"calibrate-{im}" for im, b in p["images"] if b == 2}
    assert g["ortho-block02"] == {"ortho-check", "profile-all", *mine}
    assert g["report-check"] == {f"{s}-check" for s in p["stages"] if s != "report"}


def test_a_check_runs_the_stage_when_a_stage_it_reads_from_runs_else_asks_run(small, tmp_path):
    sim, run = small
    out = tmp_path / "run"
    shutil.copytree(run, out)
    survey = str(sim / "survey.toml")
    skip, todo = {"todo": False}, {"todo": True}
    # a stage it reads from runs: to run, without asking (a bogus survey would raise)
    assert td._decide("/no/such/survey.toml", str(out), "ortho", False, skip, todo) == todo
    assert td._decide("/no/such/survey.toml", str(out), "ortho", True) == todo
    # none runs: run's own check, on the CLI's up-to-date folder
    for st in ("calibrate", "reconstruct", "ortho", "compare", "report"):
        assert td._decide(survey, str(out), st, False, skip, skip) == skip, st
    # an input newer than the stage's outputs: the check finds it
    sensor = next((out / "sensors").glob("*.json"))
    # (newer than every output: a stage that ran more than 10 s after the
    # ortho, as compare does on a loaded machine, would still be up to date)
    t = max(p.stat().st_mtime for p in out.rglob("*") if p.is_file()) + 10
    os.utime(sensor, (t, t))
    assert td._decide(survey, str(out), "ortho", False, skip) == todo
    assert td._decide(survey, str(out), "compare", False, skip, skip) == todo
