"""Environment steps per second with pixel observations: rearrange/Push-v0 (single, its Rust
vector env, Gymnasium's sync and async vector envs) beside gym-pusht's PushT-v0 at the same
128x128 pixel observation (single, sync, async), in one sitting (docs/python.md has the figures).

    pip install ./python gym-pusht
    python python/examples/bench_speed.py --seconds 10 --out bench.json

Every step returns a fresh observation image (rendering included); actions are uniform random;
episodes that end are reset (inside the vector envs, by their autoreset). Each configuration
runs for about `--seconds` after a short warm-up, and its steps (all copies counted) are
divided by the wall time.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import gymnasium as gym
import numpy as np


def time_single(env, seconds: float, rng) -> float:
    env.reset(seed=0)
    n_act = env.action_space
    sample = (lambda: int(rng.integers(0, 5))) if isinstance(n_act, gym.spaces.Discrete) else n_act.sample
    for _ in range(20):
        _, _, te, tr, _ = env.step(sample())
        if te or tr:
            env.reset()
    steps, t0 = 0, time.perf_counter()
    while True:
        for _ in range(50):
            _, _, te, tr, _ = env.step(sample())
            if te or tr:
                env.reset()
        steps += 50
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return steps / dt


def time_vector(envs, seconds: float) -> float:
    envs.reset(seed=0)
    envs.action_space.seed(0)
    for _ in range(3):
        envs.step(envs.action_space.sample())
    steps, t0 = 0, time.perf_counter()
    while True:
        for _ in range(5):
            envs.step(envs.action_space.sample())
        steps += 5 * envs.num_envs
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return steps / dt


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--sizes", default="8,32")
    ap.add_argument("--camera", default="oblique")
    ap.add_argument("--skip-pusht", action="store_true")
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rng = np.random.default_rng(0)
    rows = []

    def record(env_name, mode, n, sps):
        rows.append({"env": env_name, "mode": mode, "num_envs": n, "steps_per_s": round(sps, 1)})
        print(f"{env_name:28s} {mode:20s} {n:3d}  {sps:10.1f} steps/s", flush=True)

    import rearrange

    rid = rearrange.ENV_ID
    kw = {"camera": args.camera}
    record(rid, "single", 1, time_single(gym.make(rid, **kw), args.seconds, rng))
    for n in sizes:
        envs = gym.make_vec(rid, num_envs=n, vectorization_mode="vector_entry_point", **kw)
        record(rid, f"rust vector ({envs.num_threads} thr)", n, time_vector(envs, args.seconds))
        envs.close()
    for n in sizes:
        for mode in ("sync", "async"):
            envs = gym.make_vec(rid, num_envs=n, vectorization_mode=mode, **kw)
            record(rid, f"gymnasium {mode}", n, time_vector(envs, args.seconds))
            envs.close()

    if not args.skip_pusht:
        import gym_pusht  # noqa: F401

        pid = "gym_pusht/PushT-v0"
        pkw = {"obs_type": "pixels", "observation_width": 128, "observation_height": 128}
        record(pid, "single", 1, time_single(gym.make(pid, **pkw), args.seconds, rng))
        for n in sizes:
            for mode in ("sync", "async"):
                envs = gym.make_vec(pid, num_envs=n, vectorization_mode=mode, **pkw)
                record(pid, f"gymnasium {mode}", n, time_vector(envs, args.seconds))
                envs.close()

    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    result = {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(), "rows": rows}
    if args.out:
        tmp = args.out + ".tmp"
        with open(tmp, "w") as f:
            json.dump(result, f, indent=2)
            f.write("\n")
        os.replace(tmp, args.out)


if __name__ == "__main__":
    main()
