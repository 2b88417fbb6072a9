#!/usr/bin/env python3
"""How much of the best view a ranker over the map's ray-walk scores and the candidate's pose could pick.

Reads the CSV of `cargo run --release -p vpush-learn --example view_gain_skill -- SEED SCENES MODEL OUT.csv`
(one row per reachable candidate of every labelled step: its true gain and each scorer's score) and, with
5-fold cross-validation over scenes, trains LightGBM's LambdaRank on sets of those scores and prints, per set, the
mean share of the step's best true gain that the ranker's top candidate reveals. A study for choosing the next
learned planner, not part of vpush: it needs numpy and lightgbm (`pip install numpy lightgbm`). Use development
seeds (below 1,000,000) only.
"""
import sys

import lightgbm as lgb
import numpy as np

LOG_SCALED = {"gmclocal", "gmclocal48x36", "learned", "learnedblind", "gmclocalh0", "gmclocalh15", "rse",
              "coveredblocks"}
FEATURE_SETS = {
    "pose alone (no map)": ["x", "y", "z", "yaw", "pitch"],
    "network and pose": ["learned", "x", "y", "z", "yaw", "pitch"],
    "walks alone": ["gmclocal", "gmclocalh0", "gmclocalh15"],
    "walks and pose": ["gmc", "gmclocal", "rse", "gmclocalh0", "gmclocalh15", "coveredblocks",
                       "x", "y", "z", "yaw", "pitch"],
    "walks, network and pose": ["gmc", "gmclocal", "rse", "learned", "gmclocalh0", "gmclocalh15",
                                "coveredblocks", "x", "y", "z", "yaw", "pitch"],
    "the same and the 48 x 36 walk": ["gmc", "gmclocal", "gmclocal48x36", "rse", "learned", "gmclocalh0",
                                      "gmclocalh15", "coveredblocks", "x", "y", "z", "yaw", "pitch"],
}


def main(path, folds=5):
    d = np.genfromtxt(path, delimiter=",", names=True)
    keys = d["seed"].astype(np.int64) * 100 + d["step"].astype(np.int64)
    order = np.argsort(keys, kind="stable")
    d, keys = d[order], keys[order]
    unique, start, counts = np.unique(keys, return_index=True, return_counts=True)
    steps = [np.arange(s, s + c) for s, c in zip(start, counts)]
    gain = d["true_gain"]
    step_seed = unique // 100

    def share(score):
        kept = [gain[i][np.argmax(score[i])] / gain[i].max() for i in steps if gain[i].max() > 0]
        return float(np.mean(kept)), len(kept)

    def features(columns):
        out = []
        for c in columns:
            v = d[c].astype(float)
            if c in LOG_SCALED:
                v = np.log1p(np.maximum(v, 0.0))
            z = np.zeros_like(v)
            for i in steps:
                s = v[i].std()
                z[i] = (v[i] - v[i].mean()) / (s if s > 0 else 1.0)
            out += [v, z]
        out.append(d["step"].astype(float))
        return np.stack(out, 1)

    relevance = np.zeros(len(d), dtype=int)
    for i in steps:
        m = gain[i].max()
        if m > 0:
            relevance[i] = np.round(30 * np.maximum(gain[i], 0) / m).astype(int)
    print(f"{len(steps)} steps of {len(np.unique(step_seed))} scenes")
    print(f"{'a random candidate (expected)':<34} {np.mean([gain[i].mean() / gain[i].max() for i in steps if gain[i].max() > 0]):.3f}")
    for name in ["gmc", "gmclocal", "gmclocal48x36", "learned"]:
        print(f"{name:<34} {share(d[name])[0]:.3f}")
    scenes = np.unique(step_seed)
    for name, columns in FEATURE_SETS.items():
        x = features(columns)
        predicted = np.zeros(len(d))
        for f in range(folds):
            test = set(scenes[f::folds])
            train = [i for i in range(len(steps)) if step_seed[i] not in test]
            held = [i for i in range(len(steps)) if step_seed[i] in test]
            rows = np.concatenate([steps[i] for i in train])
            model = lgb.LGBMRanker(n_estimators=300, learning_rate=0.05, num_leaves=15, min_child_samples=20,
                                   verbose=-1, n_jobs=1, random_state=0)
            model.fit(x[rows], relevance[rows], group=[len(steps[i]) for i in train])
            held_rows = np.concatenate([steps[i] for i in held])
            predicted[held_rows] = model.predict(x[held_rows])
        print(f"ranker: {name:<26} {share(predicted)[0]:.3f}")


if __name__ == "__main__":
    main(sys.argv[1])
