"""Throughput and latency of the live node: Eclipse Cyclone DDS's Python binding publishes depth frames
(16UC1, as a RealSense does), camera info and TF on the loopback interface; `vpush ros` integrates them and
publishes the map; its report gives, per frame, the time from arrival to the map being published.

    pip install cyclonedds==11.0.1   # with the test requirements (python/requirements-test.txt)
    python python/benchmarks/ros_live_throughput.py [--frames 90] [--rate 30] [--planner gmc]

`--rate 0` publishes as fast as the publisher can (each frame after the previous frame's map came back, so
none is dropped), which measures the node's capacity; `--rate 30` is a camera's pace. Prints a JSON object.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "python" / "tests"))

import dds_types as m  # noqa: E402  (sets the loopback configuration before Cyclone DDS loads)
import vpush  # noqa: E402
from ros_episode import DEPTH_TOPIC, INFO_TOPIC, POSES, views  # noqa: E402
from test_ros_live import Robot  # noqa: E402


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=90)
    parser.add_argument("--rate", type=float, default=30.0, help="frames per second; 0: as fast as possible")
    parser.add_argument("--planner", default="gmc")
    parser.add_argument("--vpush", default=str(ROOT / "target" / "release" / "vpush"))
    args = parser.parse_args()
    world = vpush.World()
    k = world.intrinsics()
    episode = views(world, world.sample_scene(1_000_003), POSES)
    domain = 100 + os.getpid() % 100
    with tempfile.TemporaryDirectory() as tmp:
        node = subprocess.Popen(
            [args.vpush, "ros", "--domain-id", str(domain), "--frames", str(args.frames), "--seconds", "300",
             "--planner", args.planner, "--depth-topic", DEPTH_TOPIC, "--camera-info-topic", INFO_TOPIC,
             "--out", f"{tmp}/out"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        robot = Robot(domain)
        robot.wait_for_vpush()
        robot.publish_static()
        started = time.monotonic()
        for i in range(args.frames):
            view = {**episode[i % len(episode)], "nanos": (i + 1) * 10**9}
            robot.publish_view(view, k, encoding="16UC1")
            if args.rate > 0:
                time.sleep(max(0.0, started + (i + 1) / args.rate - time.monotonic()))
            else:
                robot.map_at(view["nanos"])
        sent_s = time.monotonic() - started
        node.communicate(timeout=120)
        report = json.load(open(f"{tmp}/out/report.json"))
    frames = report["per_frame"]
    median = lambda key: statistics.median(f[key] for f in frames)
    latencies = sorted(f["latency_ms"] for f in frames)
    print(json.dumps({
        "camera": [k["width"], k["height"]],
        "rate_requested": args.rate,
        "planner": args.planner,
        "frames_sent": args.frames,
        "publisher_frames_per_s": round(args.frames / sent_s, 1),
        "frames_integrated": report["frames"],
        "frames_per_s": round(report["frames_per_s"], 1),
        "latency_ms_median": round(statistics.median(latencies), 2),
        "latency_ms_p95": round(latencies[int(0.95 * (len(latencies) - 1))], 2),
        "integrate_ms_median": round(median("integrate_ms"), 2),
        "publish_ms_median": round(median("publish_ms"), 2),
        "plans": len(report["plans"]),
        "plan_ms_median": round(statistics.median(p["plan_ms"] for p in report["plans"]), 2) if report["plans"] else None,
        "node_capacity_frames_per_s": round(1000.0 / (median("integrate_ms") + median("publish_ms")), 1),
        "git_rev": report["git_rev"],
    }, indent=1))


if __name__ == "__main__":
    main()
