"""Steps per second of vpush/ShelfView-v0 from Python, single and vector environments, against the Rust
environment alone on the same actions and scenes (its example `env_throughput`): the Python layer's overhead.

    cargo build --release -p vpush-env --example env_throughput
    python python/benchmarks/steps_per_second.py [--steps 400] [--width 320 --height 240] [--repeats 3]

Each figure is the median over ``--repeats`` runs, the Rust and the Python runs alternating, so that both see
the same machine load. An episode k is the scene of seed k (or ``seed + i`` in vector environment i); a step
counts its share of the resets, as training sees them. Prints a JSON object.
"""

import argparse
import json
import pathlib
import statistics
import subprocess
import tempfile
import time

import gymnasium as gym
import numpy as np

import vpush

ROOT = pathlib.Path(__file__).resolve().parents[2]


def actions_for(steps: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, (steps, 5)).astype(np.float32)


def rust_run(path: pathlib.Path, steps: int, width: int, height: int) -> float:
    binary = ROOT / "target" / "release" / "examples" / "env_throughput"
    out = subprocess.run([str(binary), str(path), str(steps), str(width), str(height)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out)["steps_per_s"]


def python_run(actions: np.ndarray, settings: dict, encoder: str):
    """Steps per second through ``gymnasium.make`` (its checker and order wrappers included), and the share of
    the wall time outside the Rust work of the calls (``last_call_ms``): the Python layer's overhead, measured
    in the same calls, so the machine's load does not enter it."""
    env = gym.make("vpush/ShelfView-v0", encoder=encoder, truth_metrics=False, **settings)
    core = env.unwrapped.core
    rust_s = 0.0
    start = time.perf_counter()
    episode, done = 0, True
    for action in actions:
        if done:
            env.reset(seed=episode)
            rust_s += core.last_call_ms / 1e3
            episode += 1
        _, _, terminated, truncated, _ = env.step(action)
        rust_s += core.last_call_ms / 1e3
        done = terminated or truncated
    wall = time.perf_counter() - start
    return len(actions) / wall, 1.0 - rust_s / wall


def vector_run(actions: np.ndarray, settings: dict, num_envs: int, encoder: str) -> float:
    env = vpush.VectorShelfViewEnv(num_envs=num_envs, encoder=encoder, **settings)
    env.reset(seed=0)
    rounds = max(1, len(actions) // num_envs)
    start = time.perf_counter()
    for r in range(rounds):
        env.step(np.stack([actions[(r * num_envs + i) % len(actions)] for i in range(num_envs)]))
    return rounds * num_envs / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=400)
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    settings = {"camera": {"width": args.width, "height": args.height}}
    actions = actions_for(args.steps)
    runs = {"rust": [], "python": [], "python_vae": [], "vector_2": [], "vector_8": []}
    overhead = []
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / "actions.f32"
        actions.astype("<f4").tofile(path)
        for _ in range(args.repeats):
            runs["rust"].append(rust_run(path, args.steps, args.width, args.height))
            rate, share = python_run(actions, settings, "zero")
            runs["python"].append(rate)
            overhead.append(share)
            runs["python_vae"].append(python_run(actions, settings, "paper")[0])
            runs["vector_2"].append(vector_run(actions, settings, 2, "zero"))
            runs["vector_8"].append(vector_run(actions, settings, 8, "zero"))
    medians = {k: statistics.median(v) for k, v in runs.items()}
    result = {
        "steps": args.steps,
        "resolution": [args.width, args.height],
        "repeats": args.repeats,
        "git_rev": vpush.GIT_REV,
        "steps_per_s_median": medians,
        "runs": runs,
        "python_layer_share_of_wall_time": overhead,
        "python_layer_share_median": statistics.median(overhead),
        "python_over_rust_rate": medians["python"] / medians["rust"],
    }
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
