"""The views of a simulated episode as a robot's ROS 2 stack publishes them (depth, camera info, TF: a static
world -> base_link, then a moving base_link -> cam_optical), shared by the recording and the live tests."""

import numpy as np

POSES = [[0.0, 0.55, 1.1, 0.0, 20.0], [-0.2, 0.5, 1.05, -10.0, 15.0], [0.2, 0.5, 1.05, 10.0, 15.0]]
#: Where base_link is in the world frame.
BASE_OFFSET = np.array([0.0, 0.0, 0.5])
DEPTH_TOPIC = "/cam/depth/image_rect_raw"
INFO_TOPIC = "/cam/depth/camera_info"


def quaternion_xyzw(r):
    """A rotation matrix's quaternion (Shepperd's method), in float64."""
    r = np.asarray(r, np.float64)
    w = np.sqrt(max(0.0, 1.0 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
    x = np.sqrt(max(0.0, 1.0 + r[0, 0] - r[1, 1] - r[2, 2])) / 2
    y = np.sqrt(max(0.0, 1.0 - r[0, 0] + r[1, 1] - r[2, 2])) / 2
    z = np.sqrt(max(0.0, 1.0 - r[0, 0] - r[1, 1] + r[2, 2])) / 2
    x = np.copysign(x, r[2, 1] - r[1, 2])
    y = np.copysign(y, r[0, 2] - r[2, 0])
    z = np.copysign(z, r[1, 0] - r[0, 1])
    q = np.array([x, y, z, w])
    return q / np.linalg.norm(q)


def rotation_of(q):
    """The rotation matrix of a quaternion (x, y, z, w), in float64."""
    x, y, z, w = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def views(world, scene, poses=POSES):
    """Per view at t = (i + 1) s: its stamp, rendered depth (metres, NaN invalid), the renderer's
    world_from_camera, and the base_link -> cam_optical transform (translation, quaternion xyzw)."""
    out = []
    for i, pose in enumerate(poses):
        depth, _ = world.render(scene, np.float32(pose))
        m = world.world_from_camera(np.float32(pose)).astype(np.float64)
        out.append({"nanos": (i + 1) * 10**9, "depth": depth, "world_from_camera": m,
                    "translation": m[:3, 3] - BASE_OFFSET, "rotation": quaternion_xyzw(m[:3, :3])})
    return out


def camera_k(k):
    """ROS's K of vpush's intrinsics: the principal point half a pixel up and left (pixel centres at integers)."""
    return np.array([k["fx"], 0, k["cx"] - 0.5, 0, k["fy"], k["cy"] - 0.5, 0, 0, 1], np.float64)


def depth_payload(depth, encoding):
    """The image bytes, row step, and the depth the receiver gets back (16UC1 rounds to millimetres)."""
    width = depth.shape[1]
    if encoding == "32FC1":
        return depth.astype("<f4").tobytes(), 4 * width, depth
    mm = np.where(np.isfinite(depth), np.round(depth * 1000.0), 0).astype("<u2")
    sent = np.where(mm > 0, mm * np.float32(0.001), np.nan).astype(np.float32)
    return mm.tobytes(), 2 * width, sent


def through_tf(view):
    """world_from_camera as the receiver rebuilds it from TF (the quaternion's rotation), float32."""
    m = view["world_from_camera"].copy()
    m[:3, :3] = rotation_of(view["rotation"])
    return m.astype(np.float32)
