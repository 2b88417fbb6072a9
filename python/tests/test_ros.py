"""ROS 2 recordings against software no one here wrote: bags that the pure-Python `rosbags` library writes
are mapped by `vpush map --bag` into the map Python integrates from the same frames; recordings vpush writes
are read back with the right types by `rosbags` and by the `mcap` reader with its ROS 2 decoder."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

import vpush
from conftest import SMALL_CAMERA
from ros_episode import BASE_OFFSET, DEPTH_TOPIC, INFO_TOPIC, POSES, camera_k, depth_payload, through_tf, views

TYPESTORE = get_typestore(Stores.ROS2_HUMBLE)
T = TYPESTORE.types


def header(nanos, frame):
    return T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=nanos // 10**9, nanosec=nanos % 10**9), frame_id=frame
    )


def write_bag(path, world, scene, encoding):
    """A rosbag2 MCAP bag of the views (`ros_episode`), as a robot's driver would publish them; returns per view
    the depth sent, the renderer's world_from_camera and the one TF carries."""
    k = world.intrinsics()
    frames = []
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as bag:
        tf_static = bag.add_connection("/tf_static", "tf2_msgs/msg/TFMessage", typestore=TYPESTORE)
        tf = bag.add_connection("/tf", "tf2_msgs/msg/TFMessage", typestore=TYPESTORE)
        info_c = bag.add_connection(INFO_TOPIC, "sensor_msgs/msg/CameraInfo", typestore=TYPESTORE)
        depth_c = bag.add_connection(DEPTH_TOPIC, "sensor_msgs/msg/Image", typestore=TYPESTORE)
        offset = BASE_OFFSET
        identity = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
        static = T["geometry_msgs/msg/TransformStamped"](
            header=header(0, "world"), child_frame_id="base_link",
            transform=T["geometry_msgs/msg/Transform"](
                translation=T["geometry_msgs/msg/Vector3"](x=offset[0], y=offset[1], z=offset[2]), rotation=identity),
        )
        bag.write(tf_static, 0, TYPESTORE.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=[static]), "tf2_msgs/msg/TFMessage"))
        for view in views(world, scene):
            nanos, t, q = view["nanos"], view["translation"], view["rotation"]
            moving = T["geometry_msgs/msg/TransformStamped"](
                header=header(nanos, "base_link"), child_frame_id="cam_optical",
                transform=T["geometry_msgs/msg/Transform"](
                    translation=T["geometry_msgs/msg/Vector3"](x=t[0], y=t[1], z=t[2]),
                    rotation=T["geometry_msgs/msg/Quaternion"](x=q[0], y=q[1], z=q[2], w=q[3])),
            )
            bag.write(tf, nanos, TYPESTORE.serialize_cdr(T["tf2_msgs/msg/TFMessage"](transforms=[moving]), "tf2_msgs/msg/TFMessage"))
            info = T["sensor_msgs/msg/CameraInfo"](
                header=header(nanos, "cam_optical"), height=k["height"], width=k["width"], distortion_model="plumb_bob",
                d=np.zeros(5), k=camera_k(k),
                r=np.eye(3).ravel(), p=np.zeros(12), binning_x=0, binning_y=0,
                roi=T["sensor_msgs/msg/RegionOfInterest"](x_offset=0, y_offset=0, height=0, width=0, do_rectify=False),
            )
            bag.write(info_c, nanos, TYPESTORE.serialize_cdr(info, "sensor_msgs/msg/CameraInfo"))
            data, step, sent = depth_payload(view["depth"], encoding)
            image = T["sensor_msgs/msg/Image"](
                header=header(nanos, "cam_optical"), height=k["height"], width=k["width"], encoding=encoding,
                is_bigendian=0, step=step, data=np.frombuffer(data, np.uint8),
            )
            bag.write(depth_c, nanos, TYPESTORE.serialize_cdr(image, "sensor_msgs/msg/Image"))
            frames.append((sent, view["world_from_camera"].astype(np.float32), through_tf(view)))
    return frames


@pytest.mark.parametrize("encoding", ["32FC1", "16UC1"])
def test_a_rosbags_bag_maps_into_the_map_python_integrates_from_the_same_frames(vpush_bin, tmp_path, encoding):
    world = vpush.World(**SMALL_CAMERA)
    scene = world.sample_scene(1000007)
    frames = write_bag(tmp_path / "bag", world, scene, encoding)
    config = tmp_path / "small.toml"
    config.write_text("[camera]\nwidth = 160\nheight = 120\n")
    subprocess.run(
        [str(vpush_bin), "map", "--bag", str(tmp_path / "bag"), "--config", str(config), "--depth-topic",
         DEPTH_TOPIC, "--camera-info-topic", INFO_TOPIC, "--out", str(tmp_path / "out")],
        check=True, capture_output=True,
    )
    report = json.load(open(tmp_path / "out" / "report.json"))
    assert report["frames"] == len(POSES)
    from_bag = np.load(tmp_path / "out" / "map.npz")
    # With the pose as TF carries it (the quaternion, float64, then float32), the map is the same bit for bit.
    through_tf = world.new_map()
    for depth, _, world_from_camera in frames:
        through_tf.integrate(depth, world.intrinsics(), world_from_camera)
    assert np.array_equal(from_bag["log_odds"], through_tf.log_odds)
    assert np.array_equal(from_bag["height_m"], through_tf.height_m, equal_nan=True)
    assert np.array_equal(from_bag["state"], through_tf.state.astype(np.uint8))
    assert np.float32(report["entropy"]) == np.float32(through_tf.entropy())
    # With the renderer's own matrix, the quaternion's rounding (about 1e-7) moves the cells at the edges of
    # footprints: at most 0.5 % of the cells change state (measured: 556 of 150,000 at 160 x 120).
    direct = world.new_map()
    for depth, world_from_camera, _ in frames:
        direct.integrate(depth, world.intrinsics(), world_from_camera)
    differing = np.count_nonzero(from_bag["state"] != direct.state.astype(np.uint8))
    assert differing <= 0.005 * direct.state.size, differing
    assert abs(report["entropy"] - direct.entropy()) < 1e-3


def test_a_bag_without_the_topic_or_its_transforms_is_a_one_line_error(vpush_bin, tmp_path):
    world = vpush.World(**SMALL_CAMERA)
    write_bag(tmp_path / "bag", world, world.sample_scene(3), "32FC1")
    run = lambda *flags: subprocess.run([str(vpush_bin), "map", "--bag", str(tmp_path / "bag"), *flags,
                                         "--out", str(tmp_path / "o")], capture_output=True, text=True)
    missing = run("--depth-topic", "/nope")
    assert missing.returncode != 0 and "/nope" in missing.stderr and len(missing.stderr.strip().splitlines()) == 1
    wrong_frame = run("--depth-topic", DEPTH_TOPIC, "--camera-info-topic", INFO_TOPIC,
                      "--world-frame", "map")
    assert wrong_frame.returncode != 0 and "cam_optical" in wrong_frame.stderr, wrong_frame.stderr
    assert not (tmp_path / "o" / "report.json").exists()


def test_what_vpush_records_is_read_back_by_rosbags_and_mcap_with_the_right_types(vpush_bin, tmp_path):
    record = tmp_path / "views.mcap"
    subprocess.run([str(vpush_bin), "map", "--seed", "4", "--record", str(record), "--out", str(tmp_path / "m")],
                   check=True, capture_output=True)
    want = {
        "/tf": "tf2_msgs/msg/TFMessage",
        "/camera/depth/camera_info": "sensor_msgs/msg/CameraInfo",
        "/camera/depth/image_rect_raw": "sensor_msgs/msg/Image",
        "/vpush/grid_map": "grid_map_msgs/msg/GridMap",
        "/vpush/occupancy": "nav_msgs/msg/OccupancyGrid",
    }
    last_grid = None
    with AnyReader([record], default_typestore=TYPESTORE) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == want
        counts = {}
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/vpush/grid_map":
                last_grid = message
            if connection.topic == "/camera/depth/image_rect_raw":
                assert message.encoding == "32FC1" and message.step == 4 * message.width
    assert set(counts.values()) == {3}, counts
    final = np.load(tmp_path / "m" / "map.npz")
    rows, cols = final["state"].shape
    assert list(last_grid.layers) == ["occupancy", "elevation", "label"]
    assert [d.label for d in last_grid.data[0].layout.dim] == ["column_index", "row_index"]
    # grid_map's buffer: (0, 0) is the (+x, +y) corner, column-major.
    occupancy = np.asarray(last_grid.data[0].data, np.float32).reshape(rows, cols)[::-1, ::-1]
    known = final["state"] != 0
    assert np.array_equal(np.isnan(occupancy), ~known)
    assert np.allclose(occupancy[known], final["probability"][known])

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(record, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        seen = {channel.topic: (schema.name, type(decoded).__name__)
                for schema, channel, _, decoded in reader.iter_decoded_messages()}
    assert {t: s for t, (s, _) in seen.items()} == want
    assert seen["/vpush/grid_map"][1] == "GridMap"


def test_a_recorded_push_episode_replays_with_its_pushes_as_arrows(vpush_bin, tmp_path):
    config = tmp_path / "small.toml"
    config.write_text("[camera]\nwidth = 160\nheight = 120\n")
    subprocess.run([str(vpush_bin), "eval", "push", "--scenes", "1", "--pushers", "random", "--config", str(config),
                    "--record", str(tmp_path / "rec"), "--out", str(tmp_path / "eval")], check=True, capture_output=True)
    run = json.load(open(tmp_path / "eval" / "push-eval.json"))["runs"][0][0]
    record = tmp_path / "rec" / "random@0.05-1000000.mcap"
    arrows = []
    with AnyReader([record], default_typestore=TYPESTORE) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/vpush/pushes"] == "visualization_msgs/msg/MarkerArray"
        assert types["/vpush/grid_map"] == "grid_map_msgs/msg/GridMap"
        images = 0
        for connection, _, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            images += connection.topic == "/camera/depth/image_rect_raw"
            if connection.topic == "/vpush/pushes":
                arrows.extend(message.markers)
    # Humble's Marker layout, decoded by rosbags' own definition: one arrow per push, from where the push
    # starts, along its direction, as long as it.
    assert len(arrows) == len(run["pushes"]) > 0
    for arrow, push in zip(arrows, run["pushes"]):
        proposal = push["proposal"]
        tail, head = (np.array([p.x, p.y]) for p in arrow.points)
        assert arrow.type == 0 and arrow.header.frame_id == "world"
        assert np.allclose(tail, proposal["start_m"], atol=1e-6)
        assert np.isclose(np.linalg.norm(head - tail), proposal["length_m"], atol=1e-6)
        direction = [np.cos(proposal["direction_rad"]), np.sin(proposal["direction_rad"])]
        assert np.allclose((head - tail) / np.linalg.norm(head - tail), direction, atol=1e-5)
    assert images == 3 + len(run["views"]["poses"]) - run["views"]["collisions"]
    # The recording maps again (the scene changed under the views; the map is what the episode's was).
    subprocess.run([str(vpush_bin), "map", "--bag", str(record), "--config", str(config), "--out",
                    str(tmp_path / "again")], check=True, capture_output=True)
    again = json.load(open(tmp_path / "again" / "report.json"))
    assert np.float32(again["entropy"]) == np.float32(run["views"]["entropy_final"])
