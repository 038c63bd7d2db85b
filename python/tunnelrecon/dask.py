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

Resumable like ``run``: before each stage a task asks whether the stage is
up to date (its record's settings hash, its outputs newer than its inputs:
the same check, in Rust) and the stage's tasks do nothing when it is. A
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
from typing import Any, Dict, List, Optional

from . import _native


def _prepare(out_dir: str) -> bool:
    _native.remove_stale_temps(out_dir)
    return True


def _plan(survey: str) -> Dict[str, Any]:
    return json.loads(_native.run_plan(survey))


def _decide(survey: str, out_dir: str, stage: str, force: bool, _after: Any) -> Dict[str, Any]:
    """Whether the stage is to run (not up to date, or forced), and when it started."""
    todo = force or not _native.stage_up_to_date(survey, out_dir, stage)
    return {"todo": todo, "start": time.time()}


def _profile(survey: str, out_dir: str, d: Dict[str, Any]) -> Optional[List[str]]:
    return _native.profile(survey, out_dir) if d["todo"] else None


def _calibrate(survey: str, out_dir: str, image: str, d: Dict[str, Any]) -> Optional[List[str]]:
    return _native.calibrate_image(survey, out_dir, image) if d["todo"] else None


def _reconstruct(survey: str, out_dir: str, block: int, d: Dict[str, Any]) -> Optional[Any]:
    return _native.reconstruct_block(survey, out_dir, block) if d["todo"] else None


def _ortho(survey: str, out_dir: str, block: int, d: Dict[str, Any]) -> Optional[List[str]]:
    return _native.ortho_block(survey, out_dir, block) if d["todo"] else None


def _compare(survey: str, out_dir: str, block: int, d: Dict[str, Any]) -> Optional[List[str]]:
    return _native.compare_block(survey, out_dir, block) if d["todo"] else None


def _cracks(survey: str, out_dir: str, d: Dict[str, Any]) -> Optional[List[str]]:
    return _native.cracks(survey, out_dir) if d["todo"] else None


def _report(survey: str, out_dir: str, d: Dict[str, Any]) -> Optional[List[str]]:
    return [_native.report(survey, out_dir)] if d["todo"] else None


def _gather(survey: str, out_dir: str, stage: str, d: Dict[str, Any], *items: Any) -> Dict[str, Any]:
    """The stage's last task: what ``run`` writes once per stage."""
    if not d["todo"]:
        return {"stage": stage, "skipped": True, "seconds": 0.0}
    if stage == "reconstruct":
        # run lists every image cloud (block by block), then the block clouds
        outputs = [p for images, _ in items for p in images] + [p for _, blocks in items for p in blocks]
    else:
        outputs = [p for paths in items for p in paths]
    if stage == "calibrate":
        outputs.append(_native.write_calibration_csv(survey, out_dir))
    _native.record_stage(survey, out_dir, stage, outputs)
    return {"stage": stage, "skipped": False, "seconds": time.time() - d["start"]}


# the stages that run as one task
_WHOLE = {"profile": _profile, "cracks": _cracks, "report": _report}

_ITEMS = {
    "calibrate": (_calibrate, "images"),
    "reconstruct": (_reconstruct, "blocks"),
    "ortho": (_ortho, "blocks"),
    "compare": (_compare, "blocks"),
}


def run(
    survey_toml_path: "os.PathLike[str] | str",
    out_dir: "os.PathLike[str] | str",
    client: Any,
    force: bool = False,
    progress: bool = False,
) -> List[Dict[str, Any]]:
    """Run every stage of a survey that is not up to date on ``client`` (a
    ``dask.distributed.Client``), into ``out_dir``: ``tunnelrecon run
    SURVEY --out OUT_DIR`` (``force=True``: ``--force``).

    Returns one ``{"stage", "skipped", "seconds"}`` per stage, in ``run``'s
    order. Raises :class:`tunnelrecon.BadInputError` or
    :class:`tunnelrecon.TunnelreconError` with the binary's message when a
    task fails (the stages after it do not run; what finished stays, and a
    rerun resumes).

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
    prev = client.submit(_prepare, out, key=key("prepare")).result()
    futures = []
    gathers = []
    for stage in plan["stages"]:
        d = client.submit(_decide, survey, out, stage, force, prev, key=key(stage, "check"))
        if stage in _ITEMS:
            fn, kind = _ITEMS[stage]
            if kind == "images":
                items = [client.submit(fn, survey, out, im, d, key=key(stage, im)) for im, _ in plan["images"]]
            else:
                items = [
                    client.submit(fn, survey, out, b, d, key=key(stage, f"block{b:02d}")) for b in plan["blocks"]
                ]
        else:
            fn = _WHOLE[stage]
            items = [client.submit(fn, survey, out, d, key=key(stage, "all"))]
        prev = client.submit(_gather, survey, out, stage, d, *items, key=key(stage, "gather"))
        futures += [d, *items, prev]
        gathers.append(prev)
    if progress:
        from distributed import progress as dask_progress

        dask_progress(futures)
    return client.gather(gathers)
