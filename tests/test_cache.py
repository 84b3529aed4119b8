"""planner/cache.py: the keyed LRU every in-memory cache uses, the mesh key, and the disk-cache
keys and writes (the file names of an existing cache must not change)."""

from __future__ import annotations

import threading

import numpy as np
import trimesh

from planner.cache import LRU, atomic_write, cache_root, mesh_key
from planner.object_model import conforming_cache_path


def test_the_lru_forgets_the_least_recently_used():
    lru: LRU[str] = LRU(2)
    lru.put("a", "A")
    lru.put("b", "B")
    assert lru.get("a") == "A"  # a is now the most recent
    lru.put("c", "C")
    assert "b" not in lru and "a" in lru and "c" in lru
    assert lru.values() == ["A", "C"]
    assert len(lru) == 2
    lru.clear()
    assert len(lru) == 0 and lru.get("a") is None


def test_get_or_make_makes_once_and_keeps_the_first_value():
    lru: LRU[list] = LRU(4)
    made = []

    def make():
        made.append(1)
        return [len(made)]

    first = lru.get_or_make("k", make)
    assert lru.get_or_make("k", make) is first and made == [1]


def test_get_or_make_from_threads_returns_one_object():
    lru: LRU[object] = LRU(4)
    barrier = threading.Barrier(4)
    found = []

    def make():
        return object()

    def worker():
        barrier.wait()
        found.append(lru.get_or_make("k", make))

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len({id(v) for v in found}) == 1


def test_the_mesh_key_follows_the_data_not_the_object():
    box = trimesh.creation.box()
    assert mesh_key(box) == mesh_key(box.copy())
    moved = box.copy()
    moved.apply_translation([1.0, 0.0, 0.0])
    assert mesh_key(moved) != mesh_key(box)


def test_the_disk_cache_file_names_are_those_of_existing_caches(monkeypatch, tmp_path):
    """The name of a prepared-pool file is unchanged (computed by the code before
    planner/cache.py existed), so an existing cache stays readable under CACHE_VERSION 3."""
    monkeypatch.setenv("GRASP_PLANNER_CACHE", str(tmp_path))
    monkeypatch.delenv("GRASP_PLANNER_NO_DISK_CACHE", raising=False)
    points = np.arange(12, dtype=float).reshape(4, 3) / 7
    path = conforming_cache_path(points, np.array([0, 1, 2, 3]), ("sphere", 0.01))
    assert path == cache_root() / "prepared" / "c-0e1141c8925289849f341539c7c96170.npy"
    monkeypatch.setenv("GRASP_PLANNER_NO_DISK_CACHE", "1")
    assert conforming_cache_path(points, np.array([0, 1, 2, 3]), ("sphere", 0.01)) is None


def test_an_atomic_write_leaves_no_partial_file_and_skips_a_read_only_cache(tmp_path):
    target = tmp_path / "sub" / "x.bin"
    atomic_write(target, lambda f: f.write(b"abc"))
    assert target.read_bytes() == b"abc"

    def failing(f):
        f.write(b"half")
        raise OSError("disk full")

    atomic_write(target, failing)
    assert target.read_bytes() == b"abc"
    assert sorted(p.name for p in target.parent.iterdir()) == ["x.bin"]
