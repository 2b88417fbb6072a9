#!/usr/bin/env python3
"""vpush's pushes replayed in PyBullet: the same scenes, the same robot motion, the same frictions.

Not a dependency of vpush: an independent cross-check of its physics. It needs PyBullet and numpy, for example
in a virtual environment of its own:

    python3 -m venv .venv-xcheck
    .venv-xcheck/bin/pip install pybullet numpy
    cargo run --release -p vpush-push --example push_trace -- 1000000 100 pushes.jsonl gripper
    .venv-xcheck/bin/python scripts/pybullet-push-crosscheck.py pushes.jsonl --out push-crosscheck.json

Each line of the trace holds a scene before its first push, the push, vpush's physics settings, the robot's
motion (every kinematic body's parts and its pose at every physics step) and what vpush measured. The script
builds the shelf and the objects in PyBullet (same masses, friction, restitution and damping), drives the
robot's bodies through the same poses at the same time step (mass-0 bodies moved each step, with the velocity
of that step so that friction sees them move), removes them, lets the objects settle by vpush's rest rule,
and compares each object's displacement. It prints and writes the correlation of the per-push displacement
(summed over objects) and the median and 95th percentile of the difference, per push and per object.
"""

import argparse
import json
import statistics
import sys

import numpy as np
import pybullet as p

from shelf_geometry import shelf_boxes


def object_shape(shape):
    if "box" in shape:
        return p.createCollisionShape(p.GEOM_BOX, halfExtents=[v / 2 for v in shape["box"]["size_m"]])
    cylinder = shape["cylinder"]
    return p.createCollisionShape(
        p.GEOM_CYLINDER, radius=cylinder["radius_m"], height=cylinder["height_m"]
    )


def robot_body(parts):
    """A mass-0 compound body of a traced robot body's boxes and capsules."""
    kinds, halves, radii, lengths, positions, orientations = [], [], [], [], [], []
    for part in parts:
        if part["shape"] == "box":
            kinds.append(p.GEOM_BOX)
            halves.append(part["half_extents_m"])
            radii.append(0.0)
            lengths.append(0.0)
        else:
            radius, _, half_length = part["half_extents_m"]
            kinds.append(p.GEOM_CAPSULE)
            halves.append([0, 0, 0])
            radii.append(radius)
            lengths.append(2 * half_length)
        positions.append(part["position_m"])
        orientations.append(part["orientation_xyzw"])
    shape = p.createCollisionShapeArray(
        shapeTypes=kinds,
        halfExtents=halves,
        radii=radii,
        lengths=lengths,
        collisionFramePositions=positions,
        collisionFrameOrientations=orientations,
    )
    return p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape)


def replay(line):
    """PyBullet's displacement of every object for one traced push."""
    physics = line["physics"]
    p.resetSimulation()
    p.setGravity(0, 0, -9.81)
    p.setTimeStep(physics["timestep_s"])
    friction, restitution = physics["friction"], physics["restitution"]
    scene = line["scene"]
    for centre, half in shelf_boxes(scene["shelf"]):
        body = p.createMultiBody(
            baseMass=0,
            baseCollisionShapeIndex=p.createCollisionShape(p.GEOM_BOX, halfExtents=half),
            basePosition=centre,
        )
        p.changeDynamics(body, -1, lateralFriction=friction, restitution=restitution)
    objects = []
    for obj in scene["objects"]:
        body = p.createMultiBody(
            baseMass=obj["mass_kg"],
            baseCollisionShapeIndex=object_shape(obj["shape"]),
            basePosition=obj["position_m"],
            baseOrientation=obj["orientation_xyzw"],
        )
        p.changeDynamics(
            body,
            -1,
            lateralFriction=friction,
            restitution=restitution,
            linearDamping=physics["linear_damping"],
            angularDamping=physics["angular_damping"],
            # Bullet does not wake a sleeping body for a static one moved into it (vpush wakes every object).
            activationState=p.ACTIVATION_STATE_DISABLE_SLEEPING,
        )
        objects.append(body)
    trace = line["trace"]
    dt = trace["timestep_s"]
    robots = [robot_body(parts) for parts in trace["bodies"]]
    previous = None
    for poses in trace["steps"]:
        for k, (body, pose) in enumerate(zip(robots, poses)):
            p.resetBasePositionAndOrientation(body, pose[:3], pose[3:])
            if previous is not None:
                velocity = [(a - b) / dt for a, b in zip(pose[:3], previous[k][:3])]
                p.resetBaseVelocity(body, linearVelocity=velocity)
        previous = poses
        p.stepSimulation()
    for body in robots:
        p.removeBody(body)
    settle(objects, physics)
    before = np.array([o["position_m"] for o in scene["objects"]])
    after = np.array([p.getBasePositionAndOrientation(b)[0] for b in objects])
    return np.linalg.norm(after - before, axis=1)


def settle(objects, physics):
    """vpush's rest rule: every object slower than the thresholds for rest_steps steps, or max_settle_s."""
    calm = 0
    for _ in range(int(np.ceil(physics["max_settle_s"] / physics["timestep_s"]))):
        p.stepSimulation()
        still = all(
            np.linalg.norm(v) < physics["rest_linear_mps"] and np.linalg.norm(w) < physics["rest_angular_radps"]
            for v, w in (p.getBaseVelocity(b) for b in objects)
        )
        calm = calm + 1 if still else 0
        if calm >= physics["rest_steps"]:
            return


def percentile(values, q):
    return float(np.percentile(np.array(values), q)) if values else float("nan")


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("trace", help="JSON lines written by the push_trace example")
    parser.add_argument("--out", help="write the figures here as JSON")
    args = parser.parse_args()
    p.connect(p.DIRECT)
    totals_vpush, totals_bullet, per_object = [], [], []
    seeds = []
    with open(args.trace) as f:
        for text in f:
            line = json.loads(text)
            if line["outcome"]["blocked"]:
                continue
            ours = np.array(line["outcome"]["displacement_m"])
            theirs = replay(line)
            seeds.append(line["seed"])
            totals_vpush.append(float(ours.sum()))
            totals_bullet.append(float(theirs.sum()))
            per_object.extend(np.abs(ours - theirs).tolist())
            print(f"seed {line['seed']}: vpush {ours.sum():.4f} m, PyBullet {theirs.sum():.4f} m", file=sys.stderr)
    if len(seeds) < 2:
        sys.exit("fewer than two pushes to compare")
    diffs = [abs(a - b) for a, b in zip(totals_vpush, totals_bullet)]
    figures = {
        "pushes": len(seeds),
        "seeds": [min(seeds), max(seeds)],
        "body": json.loads(open(args.trace).readline())["body"],
        "correlation": float(np.corrcoef(totals_vpush, totals_bullet)[0, 1]),
        "mean_displacement_m": {"vpush": statistics.mean(totals_vpush), "pybullet": statistics.mean(totals_bullet)},
        "per_push_difference_m": {"median": statistics.median(diffs), "p95": percentile(diffs, 95)},
        "per_object_difference_m": {"median": statistics.median(per_object), "p95": percentile(per_object, 95)},
        "pybullet": p.getAPIVersion(),
    }
    print(json.dumps(figures, indent=2))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(figures, f, indent=2)


if __name__ == "__main__":
    main()
