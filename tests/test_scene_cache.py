"""The compiled scene cache: reused when nothing changed, rebuilt when an input changes, never a crash."""

import dataclasses
from pathlib import Path

import mujoco
import numpy as np
import pytest
import torch

from grit_cli.assets.objectset import load_object_set
from grit_cli.hands import load_hand
from grit_cli.sim import scene_cache
from grit_cli.sim.config import PhysicsConfig
from grit_cli.task.env import GraspEnv
from grit_cli.taxonomy.templates import load_templates


@pytest.fixture(scope="module")
def hand(menagerie_root):
    return load_hand("shadow_hand")


@pytest.fixture(scope="module")
def objects(tiny_ycb_set):
    return list(load_object_set(tiny_ycb_set))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    """An empty cache folder, and a count of the scene builds (compiles) made through it."""
    monkeypatch.setenv("GRIT_CACHE", str(tmp_path / "cache"))
    builds = []
    real = scene_cache.build_scene

    def counting(*args, **kwargs):
        builds.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(scene_cache, "build_scene", counting)
    return builds


def _entries() -> list[Path]:
    return sorted((scene_cache.paths.cache_dir() / "scenes").glob("*.npz"))


def _model_arrays(m: mujoco.MjModel) -> dict[str, np.ndarray]:
    return {k: np.array(getattr(m, k)) for k in dir(m)
            if not k.startswith("_") and isinstance(getattr(m, k), np.ndarray)}  # fmt: skip


def test_a_second_build_reads_the_same_scene_from_the_cache(cache, hand, objects):
    first = scene_cache.cached_scene(hand, objects)
    again = scene_cache.cached_scene(hand, objects)
    assert len(cache) == 1 and len(_entries()) == 1
    a, b = _model_arrays(first.master), _model_arrays(again.master)
    assert a.keys() == b.keys() and len(a) > 100
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert first.fields.keys() == again.fields.keys()
    for k in first.fields:
        np.testing.assert_array_equal(first.fields[k], again.fields[k], err_msg=k)
    assert (first.nhull, first.object_names) == (again.nhull, again.object_names)
    assert dataclasses.asdict(first.index).keys() == dataclasses.asdict(again.index).keys()
    for k, v in dataclasses.asdict(first.index).items():
        np.testing.assert_array_equal(v, getattr(again.index, k), err_msg=k)


def test_an_env_from_the_cache_steps_exactly_as_a_fresh_one(cache, hand, objects):
    templates = load_templates(hand, ["tripod", "power_sphere"])
    runs = []
    for _ in range(2):
        env = GraspEnv(hand, templates, objects, num_envs=4, backend="cpu", seed=3)
        gen = torch.Generator().manual_seed(0)
        for _ in range(5):
            obs, rew, *_ = env.step(torch.rand(4, env.num_actions, generator=gen) * 2 - 1)
        runs.append((obs["policy"].clone(), rew.clone()))
    assert len(cache) == 1
    torch.testing.assert_close(runs[0][0], runs[1][0], rtol=0, atol=0)
    torch.testing.assert_close(runs[0][1], runs[1][1], rtol=0, atol=0)


def test_an_object_change_builds_a_new_entry(cache, hand, objects):
    scene_cache.cached_scene(hand, objects)
    heavier = [dataclasses.replace(objects[0], mass=objects[0].mass * 2), *objects[1:]]
    scene = scene_cache.cached_scene(hand, heavier)
    assert len(cache) == 2 and len(_entries()) == 2
    assert scene.fields["body_mass"][0].max() == pytest.approx(objects[0].mass * 2)
    v, f = objects[1].hulls[0]
    moved = dataclasses.replace(objects[1], hulls=[(v + 1e-4, f), *objects[1].hulls[1:]])
    scene_cache.cached_scene(hand, [objects[0], moved])
    scene_cache.cached_scene(hand, objects[::-1])  # the set's order is world w's object
    assert len(cache) == 4


def test_a_physics_change_builds_a_new_entry(cache, hand, objects):
    scene_cache.cached_scene(hand, objects, PhysicsConfig())
    scene = scene_cache.cached_scene(hand, objects, PhysicsConfig(finger_kp_scale=2.0))
    assert len(cache) == 2
    assert scene.physics.finger_kp_scale == 2.0
    scene_cache.cached_scene(hand, objects, PhysicsConfig(finger_kp_scale=2.0))
    assert len(cache) == 2


def test_a_hand_change_builds_a_new_entry(cache, hand, objects, tmp_path):
    scene_cache.cached_scene(hand, objects)
    text = hand.path.read_text()
    assert "solref = [0.005, 1.0]" in text
    edited = tmp_path / "shadow_hand.toml"
    edited.write_text(text.replace("solref = [0.005, 1.0]", "solref = [0.01, 1.0]"))
    other = load_hand(edited)
    scene = scene_cache.cached_scene(other, objects)
    assert len(cache) == 2
    assert scene.master.eq_solref[0][0] == pytest.approx(0.01)


def test_templates_are_not_part_of_the_scene(cache, hand, objects):
    """The env reads templates at run time: a different template set reuses the compiled scene."""
    GraspEnv(hand, load_templates(hand, ["tripod"]), objects, num_envs=2, backend="cpu")
    env = GraspEnv(
        hand, load_templates(hand, ["power_sphere", "lateral"]), objects, num_envs=2, backend="cpu"
    )
    assert len(cache) == 1
    assert env.templates.slugs == ("power_sphere", "lateral")


def test_a_truncated_entry_is_rebuilt_with_one_warning(cache, hand, objects, capsys):
    scene_cache.cached_scene(hand, objects)
    (entry,) = _entries()
    good = entry.read_bytes()
    entry.write_bytes(good[: len(good) // 3])
    capsys.readouterr()
    scene = scene_cache.cached_scene(hand, objects)
    err = capsys.readouterr().err
    assert err.count("scene cache entry") == 1 and "rebuilding it" in err
    assert len(cache) == 2 and scene.object_names == tuple(o.name for o in objects)
    assert entry.stat().st_size == len(good)  # rewritten whole
    scene_cache.cached_scene(hand, objects)
    assert len(cache) == 2 and "scene cache" not in capsys.readouterr().err


def test_an_unwritable_cache_folder_costs_a_warning_not_the_run(cache, hand, objects, tmp_path, monkeypatch,
                                                                 capsys):  # fmt: skip
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("GRIT_CACHE", str(blocker))
    scene = scene_cache.cached_scene(hand, objects)
    assert scene.object_names == tuple(o.name for o in objects)
    assert "could not write the scene cache entry" in capsys.readouterr().err
