#!/usr/bin/env python3
"""Time per view inside the real job: `vpush map` on held-out scenes, the `render_ms` and `integrate_ms` of each
view from `report.json`, medians over all views.

    scripts/view-timings.py --bin target/release/vpush --scenes 20 --threads 1 --size 640x480

Several binaries (`--bin A --bin B`) run scene by scene in turn, so that a shared, noisy machine slows them
alike; compare them as ratios within one run. Standard library only.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile


def run_scene(binary, seed, size, threads, out):
    width, height = size
    config = os.path.join(out, "camera.toml")
    with open(config, "w", encoding="utf-8") as f:
        f.write(f"[camera]\nwidth = {width}\nheight = {height}\n")
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    subprocess.run(
        [binary, "map", "--seed", str(seed), "--config", config, "--out", out],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
    )
    with open(os.path.join(out, "report.json"), encoding="utf-8") as f:
        report = json.load(f)
    return [(v["render_ms"], v["integrate_ms"]) for v in report["views"] if "render_ms" in v]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bin", action="append", required=True, help="a vpush binary (repeatable)")
    parser.add_argument("--scenes", type=int, default=20)
    parser.add_argument("--seed-start", type=int, default=1_000_000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--size", default="640x480", help="WIDTHxHEIGHT")
    args = parser.parse_args()
    try:
        size = tuple(int(x) for x in args.size.split("x"))
        if len(size) != 2:
            raise ValueError
    except ValueError:
        sys.exit(f"--size: {args.size!r} is not WIDTHxHEIGHT")
    views = {b: [] for b in args.bin}
    firsts = {b: [] for b in args.bin}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.scenes):
            for k, binary in enumerate(args.bin):
                out = os.path.join(tmp, f"{k}")
                os.makedirs(out, exist_ok=True)
                pairs = run_scene(binary, args.seed_start + i, size, args.threads, out)
                views[binary] += pairs
                firsts[binary] += pairs[:1]
    result = {"size": args.size, "threads": args.threads, "scenes": args.scenes, "binaries": []}
    for binary, pairs in views.items():
        render = statistics.median(r for r, _ in pairs)
        integrate = statistics.median(i for _, i in pairs)
        view = statistics.median(r + i for r, i in pairs)
        first = statistics.median(r + i for r, i in firsts[binary])
        row = {
            "bin": binary,
            "views": len(pairs),
            "render_ms": round(render, 2),
            "integrate_ms": round(integrate, 2),
            "view_ms": round(view, 2),
            "first_view_ms": round(first, 2),
        }
        result["binaries"].append(row)
    json.dump(result, sys.stdout, indent=1)
    print()


if __name__ == "__main__":
    main()
