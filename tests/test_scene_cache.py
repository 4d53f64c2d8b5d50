"""The disk cache of built scenes (dsgnav.cache): what it returns is what building returns,
bit for bit, and no edit of the code that builds a scene ever reads an old file."""

from __future__ import annotations

import dataclasses
import pickle
import warnings
from pathlib import Path

import numpy as np
import pytest

from dsgnav import cache
from dsgnav_lab.scenes import observation_inputs
from sim_node.scene import load_scene

SCENES = ("office-5", "gen-3000")


def same(a: object, b: object, where: str = "value") -> None:
    """Exact equality, recursively: arrays (dtype, shape, bits), dataclasses, objects."""
    assert type(a) is type(b), where
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert np.array_equal(a, b, equal_nan=a.dtype.kind in "fc"), where
    elif isinstance(a, dict):
        assert list(a) == list(b), where
        for k in a:
            same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            same(x, y, f"{where}[{i}]")
    elif dataclasses.is_dataclass(a) or hasattr(a, "__dict__"):
        memo = ("_dsg_cache",)  # filled lazily by use (gt_dsg_binary is compared itself)
        fields = {k: v for k, v in vars(a).items() if k not in memo}
        assert fields, where
        same(fields, {k: v for k, v in vars(b).items() if k not in memo}, where)
    else:
        assert a == b or (a != a and b != b), where


@pytest.fixture
def cache_in(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("DSGNAV_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("DSGNAV_CACHE", raising=False)
    load_scene.cache_clear()
    observation_inputs.cache_clear()
    yield tmp_path / "cache"
    load_scene.cache_clear()
    observation_inputs.cache_clear()


def built(monkeypatch: pytest.MonkeyPatch, name: str) -> tuple:
    """Scene and observation inputs built in memory (the cache off)."""
    monkeypatch.setenv("DSGNAV_CACHE", "off")
    load_scene.cache_clear()
    observation_inputs.cache_clear()
    try:
        return load_scene(name, 2), observation_inputs(name, 2)
    finally:
        monkeypatch.delenv("DSGNAV_CACHE")
        load_scene.cache_clear()
        observation_inputs.cache_clear()


def test_a_cached_scene_is_the_built_scene(cache_in: Path, monkeypatch) -> None:
    for name in SCENES:
        load_scene(name, 2), observation_inputs(name, 2)  # builds and writes
    files = sorted(p.name for p in cache_in.rglob("*.pkl"))
    assert files == sorted([f"{n}.v2.pkl" for n in SCENES] * 2)
    for name in SCENES:
        fresh_scene, fresh_inputs = built(monkeypatch, name)
        load_scene.cache_clear(), observation_inputs.cache_clear()
        same(load_scene(name, 2), fresh_scene, f"{name} scene")
        assert load_scene(name, 2).gt_dsg_binary() == fresh_scene.gt_dsg_binary()
        same(observation_inputs(name, 2), fresh_inputs, f"{name} observation inputs")


def test_an_episode_is_the_same_from_the_cache(cache_in: Path, monkeypatch) -> None:
    """The environment's observations and rewards over episodes in two scenes, built in
    memory, then from the files the first pass wrote (warm), are identical."""
    from dsgnav_lab.env import EnvConfig, ObjectSearchEnv

    def play() -> list:
        env, rng, out = (
            ObjectSearchEnv(EnvConfig(scenes=list(SCENES))),
            np.random.default_rng(0),
            [],
        )
        for k, name in enumerate(SCENES):
            obs, _ = env.reset(seed=k, options={"scene": name})
            for _ in range(60):
                obs, reward, *_ = env.step(int(rng.integers(3)))
                out.append((obs.features.copy(), obs.edge_index.copy(), reward))
        return out

    for name in SCENES:
        load_scene(name, 2), observation_inputs(name, 2)
    load_scene.cache_clear(), observation_inputs.cache_clear()
    warm = play()
    monkeypatch.setenv("DSGNAV_CACHE", "off")
    load_scene.cache_clear(), observation_inputs.cache_clear()
    cold = play()
    same(warm, cold, "episode")


def test_a_torn_file_is_built_again(cache_in: Path, monkeypatch) -> None:
    load_scene("office-5", 2)
    (path,) = cache_in.glob("scene/*/office-5.v2.pkl")
    path.write_bytes(b"torn")
    load_scene.cache_clear()
    same(load_scene("office-5", 2), built(monkeypatch, "office-5")[0], "rebuilt scene")
    assert isinstance(pickle.loads(path.read_bytes()), type(load_scene("office-5", 2)))


def test_the_code_key_follows_every_source_file(tmp_path: Path) -> None:
    pkg = tmp_path / "fake_builder"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "layout.py").write_text("ROOMS = 3\n")
    alone = tmp_path / "caller.py"
    alone.write_text("X = 1\n")
    keys = []
    for rooms, x in ((3, 1), (4, 1), (3, 1), (3, 2)):
        (pkg / "sub" / "layout.py").write_text(f"ROOMS = {rooms}\n")
        alone.write_text(f"X = {x}\n")
        cache.code_key.cache_clear()
        keys.append(cache.code_key((str(pkg), str(alone))))
    cache.code_key.cache_clear()
    assert keys[0] == keys[2] and len({keys[0], keys[1], keys[3]}) == 3
    import sim_node

    assert cache._sources((sim_node, alone)) == (*sim_node.__path__, str(alone))


def test_older_code_folders_are_pruned_and_off_writes_nothing(cache_in: Path, monkeypatch) -> None:
    kind = cache_in / "thing"
    kind.mkdir(parents=True)
    for i in range(4):
        (kind / f"{i:016d}").mkdir()
    assert cache.disk_cached("thing", "a", lambda: 1, code=()) == 1
    folders = sorted(d.name for d in kind.iterdir())
    assert cache.code_key(())[:16] in folders and len(folders) == cache.KEEP_CODE_VERSIONS
    assert (kind / cache.code_key(())[:16]).stat().st_mode & 0o777 == 0o700
    assert cache.disk_cached("thing", "a", lambda: 3, code=()) == 1  # read back
    monkeypatch.setenv("DSGNAV_CACHE", "off")
    assert cache.disk_cached("thing", "b", lambda: 2, code=()) == 2
    assert not list(cache_in.rglob("b.pkl"))
    assert cache.disk_cached("thing", "a", lambda: 3, code=()) == 3  # off: not even read


def test_an_unwritable_cache_warns_once_and_builds(tmp_path: Path, monkeypatch) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("DSGNAV_CACHE_DIR", str(blocker / "cache"))
    monkeypatch.setattr(cache, "_warned", [])
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        got = [cache.disk_cached("thing", n, lambda n=n: n, code=()) for n in "ab"]
    assert got == ["a", "b"]
    assert len(seen) == 1 and "DSGNAV_CACHE=off" in str(seen[0].message)
