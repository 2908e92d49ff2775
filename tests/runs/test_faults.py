"""Faults of a workdir: corrupt checkpoints (restore falls back to the newest readable one, warns,
and a resumed run still equals an uninterrupted one) and a second writer (refused by the lock)."""

import csv
import glob
import hashlib
import os
import shutil
import signal
import subprocess
import sys

import chex
import jax
import pytest

from activeslam.runs.checkpoints import CheckpointError, load_policy
from activeslam.runs.config import ExperimentConfig
from activeslam.runs.experiment import run_experiment
from activeslam.runs.lock import LOCK_FILE, WorkdirBusy, check_unlocked, workdir_lock
from experiments import train as train_cli

# One seed, 64-step chunks: episodes end in chunks 2 and 3, so both are checkpointed (max_to_keep=2).
TINY = dict(agent="d3qn", map="env1", episodes=50, seeds=1, init="random", chunk_steps=64, eval_episodes=1,
            eval_every=0, checkpoint_every=1)
quiet = dict(progress=False, print_fn=lambda s: None)


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """A run stopped after chunk 3 (checkpoints 2 and 3): the uninterrupted run to compare with."""
    work = tmp_path_factory.mktemp("reference") / "w"
    out = run_experiment(ExperimentConfig(**TINY), str(work), stop_after_chunks=3, **quiet)
    assert sorted(os.listdir(work / "checkpoints")) == ["2", "3"]
    return work, out["state"]


def rows(path):
    with open(path, newline="") as f:
        return [{k: v for k, v in r.items() if k not in ("wall_s", "env_steps_per_s")} for r in csv.DictReader(f)]


def snapshot(work):
    """Every file under ``work`` with its bytes' hash and mtime (what "nothing written" compares)."""
    out = {}
    for path in sorted(glob.glob(str(work / "**"), recursive=True, include_hidden=True)):
        if os.path.isfile(path):
            with open(path, "rb") as f:
                out[os.path.relpath(path, work)] = (hashlib.sha1(f.read()).hexdigest(), os.stat(path).st_mtime_ns)
        else:
            out[os.path.relpath(path, work)] = None
    return out


def truncate_data_file(step_dir):
    path = max(glob.glob(str(step_dir / "state" / "ocdbt.process_0" / "d" / "*")), key=os.path.getsize)
    os.truncate(path, os.path.getsize(path) // 2)


def empty_metadata(step_dir):
    open(step_dir / "state" / "_METADATA", "w").close()


def remove_metadata_and_file_list(step_dir):
    # Without files.json (a checkpoint of an older version) orbax's own failure is the reason.
    os.remove(step_dir / "files.json")
    os.remove(step_dir / "meta" / "metadata")


@pytest.mark.parametrize("corrupt, why", [
    (truncate_data_file, "(truncated file state/ocdbt.process_0/d/"),
    (empty_metadata, "(emptied file state/_METADATA: 0 of "),
    (remove_metadata_and_file_list, "(FileNotFoundError: File meta/metadata not found.)"),
], ids=["truncated data file", "emptied metadata", "removed metadata, no files.json"])
def test_resume_falls_back_to_the_newest_intact_checkpoint_and_ends_as_if_uninterrupted(
        reference, tmp_path, corrupt, why):
    ref, ref_state = reference
    work = tmp_path / "w"
    shutil.copytree(ref, work)
    corrupt(work / "checkpoints" / "3")
    lines = []
    out = run_experiment(ExperimentConfig(**TINY), str(work), resume=True, stop_after_chunks=1, progress=False,
                         print_fn=lines.append)
    assert out["stopped_at_chunk"] == 3
    warning, resumed = lines
    assert warning.startswith(f"warning: checkpoint 3 in {work} is unreadable {why}")
    assert "; moved aside to checkpoints/3.corrupt-" in warning and warning.endswith("; using checkpoint 2")
    assert resumed.startswith(f"resumed {work} at chunk 2")
    chex.assert_trees_all_equal(jax.device_get(out["state"]), jax.device_get(ref_state))
    assert rows(work / "episodes.csv") == rows(ref / "episodes.csv")
    assert rows(work / "chunks.csv") == rows(ref / "chunks.csv")
    # Chunk 3 is checkpointed anew beside the corrupt one, moved aside; no lock file is left.
    (aside,) = glob.glob(str(work / "checkpoints" / "3.corrupt-*"))
    assert sorted(os.listdir(work / "checkpoints")) == ["2", "3", os.path.basename(aside)]
    assert not (work / LOCK_FILE).exists()
    policy = load_policy(str(work), warn=pytest.fail)
    chex.assert_trees_all_equal(jax.device_get(policy.states), jax.device_get(ref_state.agent))


def test_load_policy_falls_back_and_reads_only(reference, tmp_path, capsys):
    ref, ref_state = reference
    work = tmp_path / "w"
    shutil.copytree(ref, work)
    # Without files.json: orbax fails on the truncated file (its async leftovers stay quiet).
    os.remove(work / "checkpoints" / "3" / "files.json")
    truncate_data_file(work / "checkpoints" / "3")
    before = snapshot(work)
    policy = load_policy(str(work))
    (warning,) = capsys.readouterr().err.splitlines()
    assert warning.startswith(f"warning: checkpoint 3 in {work} is unreadable (ValueError: OUT_OF_RANGE: ")
    assert warning.endswith("; using checkpoint 2") and "moved aside" not in warning
    assert snapshot(work) == before  # evaluation reads: the corrupt checkpoint stays where it is
    shutil.rmtree(work / "checkpoints" / "3")
    older = load_policy(str(work), warn=pytest.fail)
    chex.assert_trees_all_equal(jax.device_get(policy.states), jax.device_get(older.states))
    truncate_data_file(work / "checkpoints" / "2")
    with pytest.raises(CheckpointError, match=r"^no readable checkpoint in .*: checkpoint 2 \(truncated file"):
        load_policy(str(work))


def test_no_readable_checkpoint_is_one_error_and_writes_nothing(reference, tmp_path, capsys):
    work = tmp_path / "w"
    shutil.copytree(reference[0], work)
    truncate_data_file(work / "checkpoints" / "3")
    empty_metadata(work / "checkpoints" / "2")
    before = snapshot(work)
    assert train_cli.main(["--workdir", str(work), "--resume", "--no-progress"]) == 2
    (err,) = capsys.readouterr().err.splitlines()
    assert err.startswith(f"error: no readable checkpoint in {work}: checkpoint 3 (truncated file state/")
    assert "; checkpoint 2 (emptied file state/_METADATA: 0 of " in err
    assert snapshot(work) == before


def test_a_second_writer_is_refused_naming_the_holder(reference, tmp_path, capsys):
    work = tmp_path / "w"
    shutil.copytree(reference[0], work)
    with workdir_lock(str(work)):
        before = snapshot(work)
        for argv in (["--resume"], []):
            assert train_cli.main(["--workdir", str(work), "--no-progress"] + argv) == 2
            (err,) = capsys.readouterr().err.splitlines()
            assert err.startswith(f"error: {work} is being written by PID {os.getpid()} (since ")
            assert err.endswith("); wait for it or choose another --workdir")
        with pytest.raises(WorkdirBusy, match=f"being written by PID {os.getpid()} "):
            run_experiment(ExperimentConfig(**TINY), str(work), resume=True, **quiet)
        assert snapshot(work) == before
    assert not (work / LOCK_FILE).exists()
    check_unlocked(str(work))


def test_the_lock_file_of_a_killed_process_does_not_block(tmp_path):
    work = tmp_path / "w"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time\nfrom activeslam.runs.lock import workdir_lock\n"
         f"with workdir_lock({str(work)!r}):\n    print('held', flush=True)\n    time.sleep(120)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(WorkdirBusy, match=f"being written by PID {holder.pid} "):
            check_unlocked(str(work))
        with pytest.raises(WorkdirBusy, match=f"being written by PID {holder.pid} "):
            with workdir_lock(str(work)):
                pass
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
        holder.stdout.close()
    assert f'"pid": {holder.pid},' in (work / LOCK_FILE).read_text()  # left behind by kill -9
    check_unlocked(str(work))
    with workdir_lock(str(work)):
        assert f'"pid": {os.getpid()},' in (work / LOCK_FILE).read_text()
    assert os.listdir(work) == []
