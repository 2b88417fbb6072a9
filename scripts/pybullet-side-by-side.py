#!/usr/bin/env python3
"""vpush's time per view against PyBullet's TinyRenderer on the same scenes and views, in one run.

Not a dependency of vpush: an independent cross-check. It needs PyBullet, numpy, matplotlib and Pillow, for
example in a virtual environment of its own:

    python3 -m venv .venv-xcheck
    .venv-xcheck/bin/pip install pybullet numpy matplotlib pillow
    cargo build --release -p vpush
    .venv-xcheck/bin/python scripts/pybullet-side-by-side.py --scenes 20 --out docs/side-by-side

For each scene it runs `vpush map --seed S` on one thread (RAYON_NUM_THREADS=1) and reads the three views'
render and integration times from report.json; then it builds the same scene in PyBullet (the shelf's five
boxes and every object at its pose), renders each view with the same camera pose and intrinsics with
ER_TINY_RENDERER (the renderer the authors' code uses) `--repeats` times, and takes the median. The depth of
the two renderers is compared on the pixels both see (vpush masks the gripper; PyBullet has no robot here).
It writes side-by-side.json (every figure, the seeds, the vpush revision) and side-by-side.png.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

from shelf_geometry import shelf_boxes


def build_scene(p, scene):
    """The scene as static PyBullet bodies with visual shapes (what TinyRenderer draws)."""
    p.resetSimulation()
    for centre, half in shelf_boxes(scene["shelf"]):
        visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half)
        p.createMultiBody(baseMass=0, baseVisualShapeIndex=visual, basePosition=centre)
    for obj in scene["objects"]:
        shape = obj["shape"]
        if "box" in shape:
            half = [s / 2 for s in shape["box"]["size_m"]]
            visual = p.createVisualShape(p.GEOM_BOX, halfExtents=half)
        else:
            cyl = shape["cylinder"]
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=cyl["radius_m"], length=cyl["height_m"])
        p.createMultiBody(
            baseMass=0,
            baseVisualShapeIndex=visual,
            basePosition=obj["position_m"],
            baseOrientation=obj["orientation_xyzw"],
        )


def rotate(q, v):
    """Rotates v by the unit quaternion q = (x, y, z, w)."""
    x, y, z, w = q
    u = np.array([x, y, z])
    v = np.asarray(v, dtype=float)
    return 2.0 * np.dot(u, v) * u + (w * w - np.dot(u, u)) * v + 2.0 * w * np.cross(u, v)


def render(p, view, camera):
    """One TinyRenderer image of a vpush view: seconds taken and metric z-depth (NaN where nothing)."""
    eye = np.array(view["camera_position_m"], dtype=float)
    q = view["camera_orientation_xyzw"]
    # vpush's optical frame: z forward, y down.
    forward, down = rotate(q, [0, 0, 1]), rotate(q, [0, 1, 0])
    w, h = camera["width"], camera["height"]
    near, far = camera["near_m"], camera["far_m"]
    view_matrix = p.computeViewMatrix(eye.tolist(), (eye + forward).tolist(), (-down).tolist())
    projection = p.computeProjectionMatrixFOV(camera["vertical_fov_deg"], w / h, near, far)
    t0 = time.perf_counter()
    _, _, _, depth_buffer, _ = p.getCameraImage(
        w, h, view_matrix, projection, renderer=p.ER_TINY_RENDERER, flags=p.ER_NO_SEGMENTATION_MASK
    )
    seconds = time.perf_counter() - t0
    d = np.reshape(np.asarray(depth_buffer, dtype=float), (h, w))
    z = far * near / (far - (far - near) * d)
    z[d >= 1.0 - 1e-7] = np.nan
    return seconds, z


def vpush_map(binary, seed, out):
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    subprocess.run(
        [binary, "map", "--seed", str(seed), "--out", out],
        check=True,
        env=env,
        stdout=subprocess.DEVNULL,
    )
    with open(os.path.join(out, "report.json")) as f:
        report = json.load(f)
    with open(os.path.join(out, "scene.json")) as f:
        scene = json.load(f)
    return report, scene


def depth_agreement(out, index, z_pybullet):
    """Absolute depth differences, metres, on the pixels both renderers see."""
    from PIL import Image

    mm = np.asarray(Image.open(os.path.join(out, f"depth_{index}_mm.png")), dtype=float)
    seen = (mm > 0) & np.isfinite(z_pybullet)
    return np.abs(mm[seen] / 1000.0 - z_pybullet[seen])


def plot(result, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = ["vpush render", "vpush integrate", "vpush view\n(render + integrate)", "PyBullet TinyRenderer\nrender"]
    values = [
        result["vpush_render_ms_median"],
        result["vpush_integrate_ms_median"],
        result["vpush_view_ms_median"],
        result["pybullet_render_ms_median"],
    ]
    colours = ["#4c72b0", "#55a868", "#2f4b7c", "#c44e52"]
    fig, ax = plt.subplots(figsize=(7.5, 4.2), dpi=120)
    bars = ax.bar(names, values, color=colours)
    for bar, v in zip(bars, values):
        ax.annotate(f"{v:.1f} ms", (bar.get_x() + bar.get_width() / 2, v), ha="center", va="bottom")
    ax.set_ylabel("time per view, median [ms]")
    ax.set_title(
        f"One {result['width']} x {result['height']} view, {result['scenes']} scenes x 3 views, one thread"
        f"\n(vpush {result['vpush_git_rev']}; PyBullet {result['pybullet_version']})",
        fontsize=10,
    )
    ax.set_ylim(0, max(values) * 1.2)
    fig.tight_layout()
    fig.savefig(path)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--vpush", default="target/release/vpush", help="the vpush binary")
    parser.add_argument("--scenes", type=int, default=20, help="scenes, seeds from --first-seed on")
    parser.add_argument("--first-seed", type=int, default=1_000_000)
    parser.add_argument("--repeats", type=int, default=15, help="PyBullet renders per view (median)")
    parser.add_argument("--out", default="docs/side-by-side", help="output directory")
    args = parser.parse_args()
    if args.scenes < 1 or args.repeats < 1:
        sys.exit("error: --scenes and --repeats must be at least 1")
    if not os.path.isfile(args.vpush):
        sys.exit(f"error: no vpush binary at {args.vpush}: build it with 'cargo build --release -p vpush'")

    import pybullet as p

    client = p.connect(p.DIRECT)
    render_ms, integrate_ms, view_ms, pybullet_ms, depth_errors = [], [], [], [], []
    report = None
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.first_seed, args.first_seed + args.scenes):
            out = os.path.join(tmp, str(seed))
            report, scene = vpush_map(args.vpush, seed, out)
            camera = report["config"]["camera"]
            build_scene(p, scene)
            for index, view in enumerate(report["views"]):
                if "render_ms" not in view:
                    continue
                render_ms.append(view["render_ms"])
                integrate_ms.append(view["integrate_ms"])
                view_ms.append(view["render_ms"] + view["integrate_ms"])
                times = []
                for _ in range(args.repeats):
                    seconds, z = render(p, view, camera)
                    times.append(seconds * 1e3)
                pybullet_ms.append(statistics.median(times))
                depth_errors.append(depth_agreement(out, index, z))
            print(f"seed {seed}: vpush view {statistics.median(view_ms[-3:]):.1f} ms, "
                  f"PyBullet {statistics.median(pybullet_ms[-3:]):.1f} ms", flush=True)
    p.disconnect(client)
    errors = np.concatenate(depth_errors)
    camera = report["config"]["camera"]
    result = {
        "vpush_git_rev": report["git_rev"],
        "pybullet_version": p.getAPIVersion(),
        "seeds": [args.first_seed, args.first_seed + args.scenes - 1],
        "scenes": args.scenes,
        "views": len(view_ms),
        "repeats": args.repeats,
        "width": camera["width"],
        "height": camera["height"],
        "threads": 1,
        "vpush_render_ms_median": statistics.median(render_ms),
        "vpush_integrate_ms_median": statistics.median(integrate_ms),
        "vpush_view_ms_median": statistics.median(view_ms),
        "pybullet_render_ms_median": statistics.median(pybullet_ms),
        "pybullet_over_vpush_view": statistics.median(pybullet_ms) / statistics.median(view_ms),
        "depth_pixels_compared": int(errors.size),
        "depth_abs_diff_median_mm": float(np.median(errors) * 1e3),
        "depth_abs_diff_p95_mm": float(np.percentile(errors, 95) * 1e3),
        "depth_within_1mm_share": float(np.mean(errors <= 1e-3)),
    }
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "side-by-side.json"), "w") as f:
        json.dump(result, f, indent=2)
    plot(result, os.path.join(args.out, "side-by-side.png"))
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
