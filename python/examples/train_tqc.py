"""Train sb3-contrib's TQC against vpush/ShelfView-v0 for a few thousand steps, then evaluate it against GMC
on held-out scenes.

    pip install ./python "sb3-contrib>=2.3"      # brings stable-baselines3 and torch
    python python/examples/train_tqc.py --steps 3000 --out runs/tqc

The network and schedule follow the paper's agent (TQC, 3 x 256 hidden units, 2 critics of 25 quantiles,
gamma 0.95); training scenes are seeds from 0, the evaluation's from 1,000,000. Writes ``result.json`` (wall
times, the evaluation, seed, the effective configuration and vpush's git revision) and the model.
"""

import argparse
import json
import pathlib
import time

import gymnasium as gym
import numpy as np

import vpush


def evaluate(make_action, scenes, settings):
    env = vpush.ShelfViewEnv(encoder="paper", **settings)
    reductions = []
    for seed in scenes:
        obs, info = env.reset(seed=seed)
        start = info["entropy"]
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(make_action(env, obs))
            done = terminated or truncated
        reductions.append(100.0 * (start - info["entropy"]) / start)
    return float(np.mean(reductions))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--eval-scenes", type=int, default=20)
    parser.add_argument("--out", type=pathlib.Path, default=pathlib.Path("runs/tqc"))
    args = parser.parse_args()
    from sb3_contrib import TQC  # imported here: torch is not a dependency of vpush

    settings = {"camera": {"width": 320, "height": 240}}
    env = gym.make("vpush/ShelfView-v0", encoder="paper", truth_metrics=False, **settings)
    env.reset(seed=args.seed * 1_000)  # training scenes: seeds below 1,000,000
    model = TQC(
        "MlpPolicy",
        env,
        policy_kwargs={"net_arch": [256, 256, 256], "n_critics": 2, "n_quantiles": 25},
        gamma=0.95,
        learning_starts=min(1000, args.steps // 3),
        batch_size=256,
        seed=args.seed,
        verbose=0,
        device="cpu",
    )
    start = time.perf_counter()
    model.learn(total_timesteps=args.steps)
    train_s = time.perf_counter() - start
    scenes = range(1_000_000, 1_000_000 + args.eval_scenes)
    start = time.perf_counter()
    tqc = evaluate(lambda _env, obs: model.predict(obs, deterministic=True)[0], scenes, settings)
    gmc = evaluate(lambda env, _obs: env.plan("gmc"), scenes, settings)
    eval_s = time.perf_counter() - start
    args.out.mkdir(parents=True, exist_ok=True)
    model.save(args.out / "tqc")
    result = {
        "steps": args.steps,
        "seed": args.seed,
        "train_wall_s": train_s,
        "steps_per_s": args.steps / train_s,
        "eval_scenes": [scenes.start, scenes.stop],
        "entropy_reduction_pct": {"tqc": tqc, "gmc": gmc},
        "eval_wall_s": eval_s,
        "git_rev": vpush.GIT_REV,
        "config": vpush.effective_config(**settings),
    }
    (args.out / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps({k: v for k, v in result.items() if k != "config"}, indent=2))


if __name__ == "__main__":
    main()
