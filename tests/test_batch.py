"""Batch planning (issue 7): manifests, deterministic keys and seeds, resumable output, the
process pool and Ray giving the same results, a killed batch resumed exactly once, cancel."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from planner.batch import (
    ManifestError,
    ProcessExecutor,
    RayExecutor,
    finished_keys,
    load_manifest,
    run_batch,
)
from planner.geometry.samples import SAMPLES

FAST = {"candidates": 24, "refine": 0, "pool_size": 64, "top_k": 1, "time_budget": 120.0}
"""Small plans with a budget no busy machine reaches: what they find never depends on the clock
(a budget-cut plan is not reproducible, and the runs here are compared item by item)."""


def _manifest(meshes=None, hands=("three-finger", "four-finger"), tasks=("lift_and_place", "pour")):
    meshes = [f"sample:{name}" for name in (meshes or sorted(SAMPLES))]
    return {
        "defaults": {"options": FAST},
        "product": {"mesh": meshes, "hand": list(hands), "task": list(tasks)},
    }


def _comparable(line: dict) -> dict:
    """A result line without what depends on the clock."""
    out = json.loads(json.dumps(line))
    out.pop("seconds", None)
    if out.get("ok"):
        out["result"].pop("timings", None)
    return out


def _read(path: Path) -> dict[str, dict]:
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    keys = [line["key"] for line in lines]
    assert len(keys) == len(set(keys)), "an item was recorded twice"
    return {line["key"]: _comparable(line) for line in lines}


# --------------------------------------------------------------------------------------------
# manifests
# --------------------------------------------------------------------------------------------


def test_product_with_defaults_and_derived_seeds():
    items = load_manifest(_manifest(meshes=["box", "mug"]))
    assert len(items) == 2 * 2 * 2
    assert {i["options"]["candidates"] for i in items} == {24}
    again = load_manifest(_manifest(meshes=["mug", "box"]))  # another order, same items
    assert {i["key"]: i["seed"] for i in items} == {i["key"]: i["seed"] for i in again}
    assert len({i["seed"] for i in items}) == len(items)


def test_explicit_items_and_seeds(tmp_path):
    path = tmp_path / "m.jsonl"
    path.write_text(
        '{"mesh": "sample:box", "task": "pour", "seed": 3}\n{"mesh": "box.stl", "seed": 4}\n'
    )
    items = load_manifest(path)
    assert [i["seed"] for i in items] == [3, 4]
    assert items[0]["hand"] == "three-finger" and items[0]["task"] == "pour"
    assert items[1]["mesh"] == str(tmp_path / "box.stl")  # relative to the manifest
    assert items[0]["key"] != items[1]["key"]


@pytest.mark.parametrize(
    ("manifest", "match"),
    [
        ({"items": [{"mesh": "sample:box", "colour": 1}]}, "unknown field"),
        ({"items": [{"task": "pour"}]}, "'mesh' is required"),
        ({"items": [{"mesh": "sample:box", "seed": -1}]}, "seed"),
        ({"items": [{"mesh": "sample:box", "options": {"speed": 2}}]}, "options: unknown"),
        ({"items": [{"mesh": "sample:box"}, {"mesh": "sample:box"}]}, "duplicates item 0"),
        ({"product": {"mesh": []}}, "non-empty list"),
        ({"product": {"hand": ["three-finger"]}}, "'mesh' is required"),
        ({"jobs": []}, "unknown field"),
        ({}, "no items"),
    ],
)
def test_bad_manifests(manifest, match):
    with pytest.raises(ManifestError, match=match):
        load_manifest(manifest)


def test_unreadable_and_unparsable_manifests(tmp_path):
    with pytest.raises(ManifestError, match="cannot read"):
        load_manifest(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ManifestError, match="cannot parse"):
        load_manifest(bad)


# --------------------------------------------------------------------------------------------
# running
# --------------------------------------------------------------------------------------------


def test_failures_are_recorded_and_never_stop_the_batch(tmp_path):
    items = load_manifest(
        {
            "defaults": {"options": FAST},
            "items": [
                {"mesh": "sample:nothing"},
                {"mesh": "sample:box", "hand": "no-such-hand"},
                {"mesh": "sample:box", "task": "lift_and_place"},
            ],
        }
    )
    out = tmp_path / "r.jsonl"
    summary = run_batch(items, out, ProcessExecutor(1))
    assert (summary.done, summary.failed) == (3, 2)
    lines = _read(out)
    errors = [line["error"]["message"] for line in lines.values() if not line["ok"]]
    assert any("nothing" in e for e in errors) and any("no-such-hand" in e for e in errors)
    assert [line["result"]["found"] for line in lines.values() if line["ok"]] == [True]


def test_verified_items_say_whether_their_grasp_held(tmp_path):
    verified = {"candidates": 96, "refine": 0, "verify": "dexgraspbench"}
    items = load_manifest(
        {
            "items": [
                {"mesh": "sample:box", "task": "lift_and_place", "options": verified},
                {"mesh": "sample:box", "task": "lift_and_place", "options": FAST},
            ],
        }
    )
    out = tmp_path / "r.jsonl"
    summary = run_batch(items, out, ProcessExecutor(1))
    lines = {line["item"]["options"].get("verify"): line for line in _read(out).values()}
    held = lines["dexgraspbench"]
    assert held["held"] is (held["result"]["verification"]["held"] == 1)
    assert held["held"] is held["result"]["found"]
    assert held["result"]["grasp"]["taking"]["verification"]["success"] is held["held"]
    assert lines[None]["held"] is None  # not verified: nothing claimed
    assert summary.held == int(held["held"]) and summary.to_dict()["held"] == summary.held


def test_torn_last_line_is_dropped_on_resume(tmp_path):
    out = tmp_path / "r.jsonl"
    out.write_text('{"key": "a"}\n{"key": "b"}\n{"key": "c", "ok": tr')
    assert finished_keys(out) == {"a", "b"}
    assert out.read_text() == '{"key": "a"}\n{"key": "b"}\n'


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The reference run: sample meshes x two hands x two tasks on a 2-process pool."""
    items = load_manifest(_manifest())
    out = tmp_path_factory.mktemp("batch") / "pool.jsonl"
    summary = run_batch(items, out, ProcessExecutor(2))
    assert summary.done == len(items) and summary.skipped == 0
    reference = _read(out)
    cut = [k for k, line in reference.items() if line["ok"] and line["result"]["budget_exhausted"]]
    assert not cut, f"the budget cut {cut}: those plans are not reproducible, compare nothing"
    return items, reference


@pytest.mark.slow
def test_rerun_skips_everything(uninterrupted, tmp_path):
    items, reference = uninterrupted
    out = tmp_path / "r.jsonl"
    out.write_text("".join(json.dumps({"key": k, **v}) + "\n" for k, v in reference.items()))
    summary = run_batch(items, out, ProcessExecutor(1))
    assert (summary.skipped, summary.done) == (len(items), 0)


@pytest.mark.slow
def test_ray_gives_the_results_of_the_process_pool(uninterrupted, tmp_path):
    pytest.importorskip("ray")
    items, reference = uninterrupted
    out = tmp_path / "ray.jsonl"
    summary = run_batch(items, out, RayExecutor(workers=2))
    assert summary.done == len(items)
    assert _read(out) == reference
    found = sum(line["ok"] and line["result"]["found"] for line in reference.values())
    assert found >= len(items) // 2  # a meaningful batch, not a list of failures


@pytest.mark.slow
def test_sigkill_then_resume_records_each_item_once_with_equal_results(uninterrupted, tmp_path):
    items, reference = uninterrupted
    manifest = tmp_path / "m.json"
    manifest.write_text(json.dumps(_manifest()))
    out = tmp_path / "killed.jsonl"
    command = [sys.executable, "-m", "planner.cli", "batch", str(manifest), "--out", str(out)]
    command += ["--workers", "2", "--quiet"]
    process = subprocess.Popen(command, start_new_session=True)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if out.exists() and out.read_text().count("\n") >= 5:
            break
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    partial = out.read_text().count("\n")
    assert 5 <= partial < len(items)
    subprocess.run(command, check=True)
    assert _read(out) == reference


@pytest.mark.slow
def test_cancel_stops_submitting_and_leaves_a_consistent_record(uninterrupted, tmp_path):
    items, reference = uninterrupted
    out = tmp_path / "cancelled.jsonl"
    seen = []
    summary = run_batch(
        items,
        out,
        ProcessExecutor(1),
        in_flight=1,
        progress=lambda done, total, line: seen.append(line["key"]),
        should_stop=lambda: len(seen) >= 3,
    )
    assert summary.done == 3
    recorded = _read(out)
    assert set(recorded) == set(seen)
    assert all(recorded[k] == reference[k] for k in recorded)
    rest = run_batch(items, out, ProcessExecutor(2))
    assert rest.skipped == 3 and _read(out) == reference


def test_ray_missing_is_one_error_before_any_progress(tmp_path, capsys, monkeypatch):
    """``batch --ray`` without Ray drew the progress bar twice before its error."""
    import importlib.util

    from planner.cli import main

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else find_spec(name, *a)
    )
    manifest = tmp_path / "jobs.yaml"
    manifest.write_text("items:\n  - {mesh: sample:box, hand: three-finger, task: pour}\n")
    out = tmp_path / "results.jsonl"
    assert main(["batch", str(manifest), "--out", str(out), "--ray", ""]) == 2
    err = capsys.readouterr().err
    from planner.batch import RAY_MISSING

    assert err == f"grasp-planner: error: {RAY_MISSING}\n" and "pip install ray" in err
    assert not out.exists()
