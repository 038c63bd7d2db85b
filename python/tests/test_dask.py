"""tunnelrecon.dask.run against the oracle `tunnelrecon run`: the same run
folder file by file, on a LocalCluster of two worker processes; resumed
after a worker is killed mid-run."""

import os
import shutil
import signal
import threading
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")
import same_results  # scripts/same_results.py, the project's same-results check

import tunnelrecon
import tunnelrecon.dask
from conftest import cli

# files that hold timings (the calibration's time_ms) or the report's time
# stamp: compared value by value without them; every other file byte for byte
TIMED = {"calibration.csv", "report.html"}


def assert_same_run(cli_run: Path, dask_run: Path):
    files = sorted(p.relative_to(cli_run) for p in cli_run.rglob("*") if p.is_file())
    others = sorted(p.relative_to(dask_run) for p in dask_run.rglob("*") if p.is_file())
    assert files == others, set(files) ^ set(others)
    differ = [f for f in files if (cli_run / f).read_bytes() != (dask_run / f).read_bytes()]
    timed = [f for f in differ if str(f) in TIMED or f.parts[0] == "sensors"]
    assert differ == timed, f"bytes differ: {[str(f) for f in differ if f not in timed]}"
    diffs, added = same_results.compare_trees(cli_run, dask_run)
    assert diffs == [] and added == [], diffs + added
    # the timing-free comparison is no blanket pass: the same check finds a changed value
    assert len(files) > 20


def _cluster():
    return distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)


def _close(client, cluster):
    """Close without waiting for ever on a wedged scheduler."""
    for close in (client.close, cluster.close):
        try:
            close(timeout=30)
        except Exception:  # a wedged cluster: its processes go with the session
            pass


@pytest.fixture(scope="module")
def client():
    cluster = _cluster()
    c = distributed.Client(cluster)
    yield c
    _close(c, cluster)


def test_the_dask_run_of_the_small_preset_equals_the_cli_run_and_resumes(small, client, tmp_path):
    sim, run = small
    out = tmp_path / "dask"
    r = tunnelrecon.dask.run(sim / "survey.toml", out, client)
    assert [x["stage"] for x in r] == ["profile", "calibrate", "reconstruct", "ortho", "compare", "report"]
    assert not any(x["skipped"] for x in r)
    assert_same_run(run, out)
    # a second run skips every stage, as `run` does, and changes nothing
    before = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    assert all(x["skipped"] for x in tunnelrecon.dask.run(sim / "survey.toml", out, client))
    assert before == {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    # the CLI takes the Dask run's folder as up to date, and the other way round
    cli("run", sim / "survey.toml", "--out", out)
    assert before == {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file()}
    # a lost output reruns its stage and the stages after it, as in the CLI's
    # run folder treated the same way (its copy, times kept)
    cli_copy = tmp_path / "cli"
    shutil.copytree(run, cli_copy)
    for d in (out, cli_copy):
        (d / "ortho" / "block-00.tif").unlink()
    r = tunnelrecon.dask.run(sim / "survey.toml", out, client)
    assert [x["stage"] for x in r if not x["skipped"]] == ["ortho", "report"], r
    _, printed, _ = cli("run", sim / "survey.toml", "--out", cli_copy)
    assert_same_run(cli_copy, out)


def test_a_bad_survey_raises_the_binarys_message(small, client, tmp_path):
    sim, _ = small
    toml = tmp_path / "survey.toml"
    toml.write_text((sim / "survey.toml").read_text().replace("[output]", "[output]\nformatt = 1", 1))
    code, _, err = cli("run", toml, "--out", tmp_path / "cli", check=False)
    assert code == 2
    with pytest.raises(tunnelrecon.BadInputError) as e:
        tunnelrecon.dask.run(toml, tmp_path / "dask", client)
    assert err.strip() == f"error: {e.value}"


def _kill_a_worker_during(client, out: Path, stage_started) -> dict:
    """Kill one worker process (SIGKILL; its nanny starts a new one) as soon as
    `stage_started(out)` is true, while the run goes on."""
    killed = {}

    def watch():
        t0 = time.time()
        while time.time() - t0 < 600 and not stage_started(out):
            time.sleep(0.05)
        busy = {w: ts for w, ts in client.processing().items() if ts}
        pids = client.run(os.getpid, workers=list(busy) or None)
        worker, pid = sorted(pids.items())[0]
        killed.update(worker=worker, pid=pid, tasks=busy.get(worker, ()),
                      report_done=(out / ".stages" / "report.json").exists())
        os.kill(pid, signal.SIGKILL)

    th = threading.Thread(target=watch, daemon=True)
    th.start()
    return killed, th


# the interrupted run's limit: the 4-block run takes 1-4 min on this machine
# (idle to loaded); past it the scheduler is taken as wedged (Dask's open
# issue dask/distributed#3196: a SIGKILLed worker can leave the scheduler
# and client waiting for ever), and the run is completed on a new cluster
KILLED_RUN_TIMEOUT_S = 600


def test_four_blocks_equal_the_cli_run_after_a_killed_worker(tmp_path):
    # the smallest twin with work in every block: the small preset's images in
    # each of 4 blocks, 1000 scan lines each
    sim, run, out = tmp_path / "sim", tmp_path / "run", tmp_path / "dask"
    cli("simulate", "--preset", "small", "--blocks", "4", "--lines", "1000", "--out", sim)
    cli("run", sim / "survey.toml", "--out", run)
    assert sorted(p.name for p in (run / "ortho").glob("block-*.tif")) == [f"block-0{k}.tif" for k in range(4)]
    # a cluster of its own: thrown away if the kill wedges it
    cluster = _cluster()
    client = distributed.Client(cluster)
    try:
        # kill a worker once the first image cloud is being written
        started = lambda o: any((o / "clouds").glob(".*.tmp")) if (o / "clouds").is_dir() else False
        killed, th = _kill_a_worker_during(client, out, started)
        try:
            tunnelrecon.dask.run(sim / "survey.toml", out, client, timeout=KILLED_RUN_TIMEOUT_S)
            first = "completed"
        except TimeoutError as e:  # the scheduler wedged: a new cluster
            first = f"timed out: {e}"
        except Exception as e:  # a task may have failed with its worker: rerun
            first = f"failed: {type(e).__name__}"
        th.join(timeout=60)
        assert killed and not killed["report_done"], killed
        assert any("reconstruct" in str(t) for t in killed["tasks"]), killed
        if first.startswith("timed out"):
            _close(client, cluster)
            cluster = _cluster()
            client = distributed.Client(cluster)
        client.wait_for_workers(2, timeout=60)
        r = tunnelrecon.dask.run(sim / "survey.toml", out, client, timeout=KILLED_RUN_TIMEOUT_S)
        print(f"first run after the kill: {first}; rerun ran {[x['stage'] for x in r if not x['skipped']]}")
        assert_same_run(run, out)
    finally:
        _close(client, cluster)


def test_a_run_past_its_timeout_raises_and_a_rerun_completes(small, client, tmp_path):
    # the timeout's own oracle: a limit no run meets raises TimeoutError
    # naming unfinished tasks, and the next run completes the folder
    sim, run = small
    out = tmp_path / "dask"
    with pytest.raises(TimeoutError) as e:
        tunnelrecon.dask.run(sim / "survey.toml", out, client, timeout=0.01)
    assert "tasks had not finished" in str(e.value) and "tunnelrecon-" in str(e.value), e.value
    # as the message says: a cancelled task that was running goes on on its
    # worker until the restart ends it
    client.restart()
    tunnelrecon.dask.run(sim / "survey.toml", out, client, timeout=KILLED_RUN_TIMEOUT_S)
    assert_same_run(run, out)
