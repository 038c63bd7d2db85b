"""``tunnelrecon run`` on a Dask cluster: :func:`run`.

The survey's stages become tasks on a ``dask.distributed.Client``: the
profile once; then per image the calibration; per block the reconstruction
(its images' clouds and its stitched cloud), the developed orthophoto and
the comparison against the MLS cloud; the cracks on the orthos when the
survey enables them (one task); then the report. Each stage ends with
a *gather* task that writes what ``run`` writes once for the stage
(calibration.csv, the stage record DIR/.stages/<stage>.json with the
outputs in ``run``'s order), so the run folder holds the bytes
``tunnelrecon run`` writes (but for the report's time stamp and the
timings, which differ between any two runs).

The graph has no barrier between stages: a task waits for the tasks of its
own image or block before it and for nothing else (:func:`graph`): a
block's reconstruction for its own images' calibrations (and the profile),
its ortho and comparison for those and for its reconstruction, so that a
block's ortho runs beside another block's reconstruction; the cracks for
the ortho stage; the report for every stage. The gathers follow each other
in ``run``'s order.

Resumable like ``run``: for each stage a *check* task decides whether it
runs: it does when a stage whose outputs it reads runs (``run``'s check,
made after that stage, would find its inputs newer than its outputs), else
when ``run``'s check says so now (its record's settings hash, its outputs
newer than its inputs: the same check, in Rust); the stage's tasks do
nothing when it is up to date. A
task lost with a killed worker is run again by Dask on another worker
(every output is written to a temporary name and renamed, so a killed task
leaves no half-written file); a run that stopped is completed by running it
again. The workers must see ``survey_toml_path``, the files it names and
``out_dir`` at the same paths (shared storage). Progress: the Dask
dashboard (task names ``tunnelrecon-<stage>-<item>``), or ``progress=True``
for :func:`distributed.progress`.
"""

import json
import os
import time
import uuid
from typing import Any, Dict, List, Optional, Tuple

from . import _native


def _prepare(out_dir: str) -> bool:
    _native.remove_stale_temps(out_dir)
    return True


def _plan(survey: str) -> Dict[str, Any]:
    return json.loads(_native.run_plan(survey))


# the stages whose outputs a stage reads (survey::run_stage::stage_inputs):
# the profile (profile.json, blocks.csv), the sensor records of the
# calibration, the ortho stage's record for the cracks, every stage's record
# for the report. Nothing else: the ortho and the comparison of a block read
# its images' sensors, not its clouds (compare samples the reconstruction
# from the sensors: recon_stage::block_sample).
_UPSTREAM = {
    "profile": (),
    "calibrate": ("profile",),
    "reconstruct": ("profile", "calibrate"),
    "ortho": ("profile", "calibrate"),
    "compare": ("profile", "calibrate"),
    "cracks": ("ortho",),
    "report": ("profile", "calibrate", "reconstruct", "ortho", "compare", "cracks"),
}


def _decide(survey: str, out_dir: str, stage: str, force: bool, *upstream: Dict[str, Any]) -> Dict[str, Any]:
    """Whether the stage is to run: forced, or a stage whose outputs it reads
    runs (rewriting them, so that ``run``'s check, made after that stage,
    would find them newer than the stage's outputs), or else the check says
    so (``run``'s check: when none of the stages it reads from runs, its
    inputs do not change during the run, so the answer is the same now as
    after them)."""
    todo = force or any(u["todo"] for u in upstream) or not _native.stage_up_to_date(survey, out_dir, stage)
    return {"todo": todo}


def _timed(fn: Any, *args: Any) -> Dict[str, Any]:
    t0 = time.time()
    out = fn(*args)
    return {"out": out, "start": t0, "end": time.time()}


def _item(
    stage: str, survey: str, out_dir: str, item: Any, d: Dict[str, Any], *_after: Any
) -> Optional[Dict[str, Any]]:
    """One task of a stage (``item``: its image or block, None for a stage
    of one task; ``_after``: the tasks whose outputs it reads, for Dask's
    order only); nothing when the stage is up to date."""
    if not d["todo"]:
        return None
    if item is None:
        return _timed(getattr(_native, _WHOLE[stage]), survey, out_dir)
    return _timed(getattr(_native, _ITEMS[stage][0]), survey, out_dir, item)


def _gather(survey: str, out_dir: str, stage: str, d: Dict[str, Any], _prev: Any, *items: Any) -> Dict[str, Any]:
    """The stage's last task: what ``run`` writes once per stage (after the
    record of the stage before it: ``_prev``)."""
    if not d["todo"]:
        return {"stage": stage, "skipped": True, "seconds": 0.0}
    outs = [x["out"] for x in items]
    if stage == "reconstruct":
        # run lists every image cloud (block by block), then the block clouds
        outputs = [p for images, _ in outs for p in images] + [p for _, blocks in outs for p in blocks]
    elif stage == "report":
        outputs = outs
    else:
        outputs = [p for paths in outs for p in paths]
    if stage == "calibrate":
        outputs.append(_native.write_calibration_csv(survey, out_dir))
    _native.record_stage(survey, out_dir, stage, outputs)
    # the stage's span, its first task's start to its last task's end (stages
    # overlap now: their seconds add up to more than the run's)
    seconds = max(x["end"] for x in items) - min(x["start"] for x in items) if items else 0.0
    return {"stage": stage, "skipped": False, "seconds": seconds}


# the stages that run as one task, and those of one task per image or block
# (by the name of the entry point in _native)
_WHOLE = {"profile": "profile", "cracks": "cracks", "report": "report"}
_ITEMS = {
    "calibrate": ("calibrate_image", "images"),
    "reconstruct": ("reconstruct_block", "blocks"),
    "ortho": ("ortho_block", "blocks"),
    "compare": ("compare_block", "blocks"),
}


class Dep(str):
    """In :func:`graph`'s arguments: the result of the task of this key."""


def graph(plan: Dict[str, Any], survey: str, out_dir: str, force: bool, key: Any) -> List[Tuple[str, Any, tuple]]:
    """The run's tasks, ``(key, function, arguments)`` in submission order
    (:func:`run` gives the earlier the higher Dask priority), a :class:`Dep`
    argument standing for the result of the task of that key. A task waits
    for the tasks of its own image or block before it and for nothing else:
    a block's reconstruct for its images' calibrations (and the profile,
    and its stage's check); the block's ortho and compare for them and for
    the block's reconstruct (run's order within a block: the longest task of
    a block first, and a block whose reconstruction failed goes no further);
    the cracks for the ortho stage, the report for every stage. The gathers
    (the stage records) follow each other in ``run``'s order, and no task
    but the cracks', the report's and the gathers' waits for one."""
    stages = plan["stages"]
    tasks: List[Tuple[str, Any, tuple]] = []
    check: Dict[str, Dep] = {}
    items: Dict[str, List[Dep]] = {}
    gathers: Dict[str, Dep] = {}
    calibrated: Dict[str, Dep] = {}
    rebuilt: Dict[int, Dep] = {}
    prev: Any = None
    for stage in stages:
        ups = [check[u] for u in _UPSTREAM[stage] if u in check]
        check[stage] = Dep(key(stage, "check"))
        tasks.append((check[stage], _decide, (survey, out_dir, stage, force, *ups)))
        if stage in _ITEMS:
            kind = _ITEMS[stage][1]
            these = []
            if kind == "images":
                for im, _ in plan["images"]:
                    k = Dep(key(stage, im))
                    calibrated[im] = k
                    tasks.append((k, _item, (stage, survey, out_dir, im, check[stage], *items["profile"])))
                    these.append(k)
            else:
                for b in plan["blocks"]:
                    k = Dep(key(stage, f"block{b:02d}"))
                    mine = [calibrated[im] for im, bb in plan["images"] if bb == b]
                    if stage == "reconstruct":
                        rebuilt[b] = k
                    elif b in rebuilt:
                        mine.append(rebuilt[b])
                    tasks.append((k, _item, (stage, survey, out_dir, b, check[stage], *items["profile"], *mine)))
                    these.append(k)
        else:
            after = {"profile": [], "cracks": [gathers["ortho"]] if "ortho" in gathers else [],
                     "report": list(gathers.values())}[stage]
            k = Dep(key(stage, "all"))
            tasks.append((k, _item, (stage, survey, out_dir, None, check[stage], *after)))
            these = [k]
        items[stage] = these
        gathers[stage] = Dep(key(stage, "gather"))
        tasks.append((gathers[stage], _gather, (survey, out_dir, stage, check[stage], prev, *these)))
        prev = gathers[stage]
    return tasks


def run(
    survey_toml_path: "os.PathLike[str] | str",
    out_dir: "os.PathLike[str] | str",
    client: Any,
    force: bool = False,
    progress: bool = False,
    timeout: Optional[float] = None,
) -> List[Dict[str, Any]]:
    """Run every stage of a survey that is not up to date on ``client`` (a
    ``dask.distributed.Client``), into ``out_dir``: ``tunnelrecon run
    SURVEY --out OUT_DIR`` (``force=True``: ``--force``).

    Returns one ``{"stage", "skipped", "seconds"}`` per stage, in ``run``'s
    order. Raises :class:`tunnelrecon.BadInputError` or
    :class:`tunnelrecon.TunnelreconError` with the binary's message when a
    task fails (the tasks that read its outputs do not run, nor is any stage
    record after it written; tasks of other blocks that were running finish;
    what finished stays, and a rerun resumes).

    ``timeout``: seconds to wait for the whole run (None: no limit). When it
    passes, the run's tasks are cancelled and :class:`TimeoutError` names the
    tasks that had not finished; what finished stays, and a rerun resumes
    after ``client.restart()`` (a cancelled task that was running goes on on
    its worker until then). A
    guard against a scheduler that stops scheduling: Dask's own open issue
    dask/distributed#3196 ("KilledWorker deadlock": a worker killed by
    SIGKILL at the wrong moment can leave the scheduler and client waiting
    for ever); after it, restart the cluster (``client.restart()`` or a new
    one) and run again.

    >>> from dask.distributed import Client, LocalCluster     # doctest: +SKIP
    >>> client = Client(LocalCluster(n_workers=2, threads_per_worker=1))  # doctest: +SKIP
    >>> tunnelrecon.dask.run("sim/survey.toml", "run/", client)  # doctest: +SKIP
    """
    survey = os.path.abspath(os.fspath(survey_toml_path))
    out = os.path.abspath(os.fspath(out_dir))
    tok = uuid.uuid4().hex[:8]

    def key(*parts: Any) -> str:
        return "-".join(["tunnelrecon", *(str(p) for p in parts), tok])

    plan = client.submit(_plan, survey, key=key("plan")).result()
    # the temporaries killed processes left, removed before any task writes
    # (and never again: a result lost with a worker is recomputed, and this
    # is no task to repeat while others write)
    client.submit(_prepare, out, key=key("prepare")).result()
    futures: Dict[str, Any] = {}
    tasks = graph(plan, survey, out, force, key)
    for i, (k, fn, args) in enumerate(tasks):
        # (a key is a plain str for Dask); the earlier submitted, the higher
        # the priority: Dask's default ties tasks submitted within its
        # fifo-timeout, and a worker runs the ready tasks it holds by priority
        deps = (futures[a] if isinstance(a, Dep) else a for a in args)
        futures[k] = client.submit(fn, *deps, key=str(k), priority=len(tasks) - i)
    gathers = [futures[key(stage, "gather")] for stage in plan["stages"]]
    if progress:
        from distributed import progress as dask_progress

        dask_progress(list(futures.values()))
    if timeout is not None:
        from distributed import wait

        try:
            wait(gathers, timeout=timeout)
        except TimeoutError:
            pending = sorted(k for k, f in futures.items() if not f.done())
            client.cancel(list(futures.values()))
            raise TimeoutError(
                f"the run did not finish within {timeout:g} s; {len(pending)} of {len(futures)} tasks "
                f"had not finished (the first: {', '.join(pending[:5])}); its tasks are cancelled, "
                "what finished stays: restart the cluster and run again to resume"
            ) from None
    return client.gather(gathers)
