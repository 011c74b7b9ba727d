"""The scene generators a stream draws from: ``near`` scenes keep their rules (the target 3-12 cm
from the object, no obstacle centre within 5 cm of the straight path), ``train`` scenes always
have an obstacle on it, and a stream's scene seeds are the same whatever the distribution."""

import math

import pytest

import rearrange


def segment_distance(p, a, b):
    ab = (b[0] - a[0], b[1] - a[1])
    l2 = ab[0] ** 2 + ab[1] ** 2
    t = max(0.0, min(1.0, ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / l2))
    return math.hypot(p[0] - a[0] - ab[0] * t, p[1] - a[1] - ab[1] * t)


def scenes(distribution, n=20, seed=11):
    env = rearrange.PushEnv(distribution=distribution)
    out = []
    for k in range(n):
        _, info = env.reset(seed=seed if k == 0 else None)
        out.append((env.scene(), info["scene_seed"]))
    return out


def test_near_scenes_keep_their_rules():
    near = scenes("near")
    for scene, _ in near:
        a, b = scene["object"]["pos"], scene["target"]
        assert 3.0 - 0.015 <= math.hypot(b[0] - a[0], b[1] - a[1]) <= 12.0 + 0.015
        assert len(scene["obstacles"]) == 2
        assert all(segment_distance(o["pos"], a, b) >= 5.0 - 1e-3 for o in scene["obstacles"])
    # The training scenes of the same stream block the straight path, on the same scene seeds.
    train = scenes("train")
    assert [s for _, s in train] == [s for _, s in near]
    for scene, _ in train:
        a, b = scene["object"]["pos"], scene["target"]
        assert any(segment_distance(o["pos"], a, b) <= 2.0 + 1e-3 for o in scene["obstacles"])


def test_a_reset_option_picks_near_for_one_episode():
    env = rearrange.PushEnv()
    env.reset(seed=5, options={"distribution": "near"})
    a, b = env.scene()["object"]["pos"], env.scene()["target"]
    assert math.hypot(b[0] - a[0], b[1] - a[1]) <= 12.0 + 0.015
    with pytest.raises(ValueError, match="'train', 'test' or 'near'"):
        rearrange.PushEnv(distribution="far")
