"""The live node against software no one here wrote: Eclipse Cyclone DDS's Python binding publishes a simulated
episode's depth frames, camera info and TF on the loopback interface, as a robot's driver would; `vpush ros`
integrates them and publishes the map and the next view; the test receives them over DDS and compares them
with the map `vpush map --bag` makes offline from the same frames. Bounded in time; loopback only."""

import json
import os
import subprocess
import time

from dataclasses import dataclass

import numpy as np
import pytest

import dds_types as m
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic

import vpush
from conftest import SMALL_CAMERA
from ros_episode import BASE_OFFSET, DEPTH_TOPIC, INFO_TOPIC, camera_k, depth_payload, views
from test_ros import write_bag

RELIABLE = Policy.Reliability.Reliable(max_blocking_time=10**8)
LATCHED = Qos(RELIABLE, Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
STREAM = Qos(RELIABLE, Policy.Durability.Volatile, Policy.History.KeepLast(10))
#: Every wait of the test is bounded by this, seconds.
TIMEOUT_S = 30


@dataclass
class NotATfMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    text: str


def wait_for(what, condition, timeout_s=TIMEOUT_S):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.01)
    pytest.fail(f"timed out after {timeout_s} s waiting for {what}")


class Robot:
    """A robot's driver and tf2 broadcasters on one DDS participant, and a map client."""

    def __init__(self, domain):
        self.dp = DomainParticipant(domain)
        topic = lambda name, kind: Topic(self.dp, "rt" + name, kind)
        self.tf_static = DataWriter(self.dp, topic("/tf_static", m.TFMessage), qos=LATCHED)
        self.tf = DataWriter(self.dp, topic("/tf", m.TFMessage), qos=STREAM)
        self.info = DataWriter(self.dp, topic(INFO_TOPIC, m.CameraInfo), qos=STREAM)
        self.depth = DataWriter(self.dp, topic(DEPTH_TOPIC, m.Image), qos=STREAM)
        self.grid = DataReader(self.dp, topic("/vpush/grid_map", m.GridMap), qos=LATCHED)
        self.occupancy = DataReader(self.dp, topic("/vpush/occupancy", m.OccupancyGrid), qos=LATCHED)
        self.next_view = DataReader(self.dp, topic("/vpush/next_view", m.PoseStamped), qos=LATCHED)

    def wait_for_vpush(self):
        for writer in (self.tf, self.info, self.depth):
            wait_for("vpush's subscriptions", writer.get_matched_subscriptions)
        wait_for("vpush's map publication", self.grid.get_matched_publications)

    def publish_static(self):
        identity = m.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
        o = BASE_OFFSET
        self.tf_static.write(m.TFMessage(transforms=[m.TransformStamped(
            header=m.header(0, "world"), child_frame_id="base_link",
            transform=m.Transform(translation=m.Vector3(x=o[0], y=o[1], z=o[2]), rotation=identity))]))

    def publish_view(self, view, k, encoding="32FC1", frame="cam_optical"):
        nanos, t, q = view["nanos"], view["translation"], view["rotation"]
        self.tf.write(m.TFMessage(transforms=[m.TransformStamped(
            header=m.header(nanos, "base_link"), child_frame_id="cam_optical",
            transform=m.Transform(translation=m.Vector3(x=t[0], y=t[1], z=t[2]),
                                  rotation=m.Quaternion(x=q[0], y=q[1], z=q[2], w=q[3])))]))
        self.info.write(m.CameraInfo(
            header=m.header(nanos, frame), height=k["height"], width=k["width"], distortion_model="plumb_bob",
            d=[0.0] * 5, k=list(camera_k(k)), r=list(np.eye(3).ravel()), p=[0.0] * 12, binning_x=0, binning_y=0,
            roi=m.RegionOfInterest(x_offset=0, y_offset=0, height=0, width=0, do_rectify=False)))
        data, step, _ = depth_payload(view["depth"], "32FC1" if encoding == "rgb8" else encoding)
        self.depth.write(m.Image(header=m.header(nanos, frame), height=k["height"], width=k["width"],
                                 encoding=encoding, is_bigendian=0, step=step, data=data))

    def map_at(self, nanos):
        """The grid map and occupancy grid vpush published for the frame stamped `nanos`."""
        got = {}

        def arrived():
            for name, reader in (("grid", self.grid), ("occupancy", self.occupancy)):
                for sample in reader.take(10):
                    if m.nanos_of(sample.header) == nanos:
                        got[name] = sample
            return len(got) == 2

        wait_for(f"the map of the frame at {nanos * 1e-9} s", arrived)
        return got["grid"], got["occupancy"]


def grid_layer(grid, name, shape):
    """A grid_map layer in the map's (row = y, column = x) order: grid_map's buffer starts at (+x, +y), column-major."""
    data = np.asarray(grid.data[grid.layers.index(name)].data, np.float32)
    return data.reshape(shape)[::-1, ::-1]


def offline_occupancy(path, shape):
    """The occupancy grid of `vpush map --bag`'s grid_map.mcap, read with the `mcap` reader."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, decoded in reader.iter_decoded_messages():
            if channel.topic == "/vpush/occupancy":
                return np.asarray(decoded.data, np.int8).reshape(shape)
    pytest.fail(f"{path} has no occupancy grid")


@pytest.fixture
def live_node(vpush_bin, tmp_path):
    """`vpush ros` on a domain of its own (no clash with parallel runs), stopped after 3 frames or 60 s."""
    domain = 100 + os.getpid() % 100
    config = tmp_path / "small.toml"
    config.write_text("[camera]\nwidth = 160\nheight = 120\n[ros]\ntf_wait_s = 0.2\n")
    node = subprocess.Popen(
        [str(vpush_bin), "ros", "--config", str(config), "--domain-id", str(domain), "--frames", "3",
         "--seconds", "60", "--depth-topic", DEPTH_TOPIC, "--camera-info-topic", INFO_TOPIC,
         "--out", str(tmp_path / "live")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    yield node, domain, config
    if node.poll() is None:
        node.kill()
        node.wait()


def test_a_cyclone_dds_robot_gets_the_map_that_its_frames_make_offline(vpush_bin, tmp_path, live_node):
    node, domain, config = live_node
    world = vpush.World(**SMALL_CAMERA)
    scene = world.sample_scene(1000007)
    k = world.intrinsics()
    episode = views(world, scene)
    robot = Robot(domain)
    # Another participant, which sends bytes that are not a TFMessage while calling its type one.
    liar = DomainParticipant(domain)
    garbage = DataWriter(liar, Topic(liar, "rt/tf", NotATfMessage), qos=STREAM)
    robot.wait_for_vpush()
    wait_for("vpush's /tf subscription", garbage.get_matched_subscriptions)
    robot.publish_static()
    # The empty map (stamp 0) that vpush publishes at start reaches us once vpush has matched this participant
    # (its best-effort readers drop what comes from a writer they do not know yet, and discovery is not
    # symmetric in time); the first frame's map coming back then shows the frames flow.
    empty_grid, _ = robot.map_at(0)
    assert np.all(np.isnan(np.asarray(empty_grid.data[0].data, np.float32)))
    robot.publish_view(episode[0], k)
    maps = [robot.map_at(episode[0]["nanos"])]
    # Bad input: an encoding vpush cannot read, a frame no transform reaches, and the liar's bytes (sent three
    # times: its writer came up last). Each is one warning naming what was wrong, and the node goes on.
    robot.publish_view({**episode[0], "nanos": 500_000_000}, k, encoding="rgb8")
    robot.publish_view({**episode[0], "nanos": 600_000_000}, k, frame="nowhere")
    for _ in range(3):
        garbage.write(NotATfMessage(text="not a transform"))
        time.sleep(0.05)
    for view in episode[1:]:
        robot.publish_view(view, k)
        maps.append(robot.map_at(view["nanos"]))
    next_view = wait_for("a next view", lambda: robot.next_view.take(10))[-1]
    out, err = node.communicate(timeout=TIMEOUT_S)
    assert node.returncode == 0, err
    warnings = [line for line in err.splitlines() if "warning" in line]
    malformed = [w for w in warnings if "/tf" in w and "malformed CDR of tf2_msgs/msg/TFMessage" in w]
    assert 1 <= len(malformed) <= 3, err
    assert len([w for w in warnings if "rgb8" in w and DEPTH_TOPIC in w]) == 1, err
    assert len([w for w in warnings if "nowhere" in w]) == 1, err
    assert len(warnings) == 2 + len(malformed), err

    # Offline: the same frames in a rosbags bag, mapped by `vpush map --bag`.
    write_bag(tmp_path / "bag", world, scene, "32FC1")
    subprocess.run([str(vpush_bin), "map", "--bag", str(tmp_path / "bag"), "--config", str(config),
                    "--depth-topic", DEPTH_TOPIC, "--camera-info-topic", INFO_TOPIC, "--out", str(tmp_path / "off")],
                   check=True, capture_output=True)
    offline = np.load(tmp_path / "off" / "map.npz")
    live = np.load(tmp_path / "live" / "map.npz")
    for layer in ("log_odds", "height_m", "state"):
        assert np.array_equal(live[layer], offline[layer], equal_nan=True), layer

    grid, occupancy = maps[-1]
    shape = offline["state"].shape
    known = offline["state"] != 0
    probability = grid_layer(grid, "occupancy", shape)
    assert np.array_equal(np.isnan(probability), ~known)
    assert np.array_equal(probability[known], offline["probability"][known])
    elevation = grid_layer(grid, "elevation", shape)
    assert np.array_equal(np.isnan(elevation), np.isnan(offline["height_m"]))
    assert (occupancy.info.height, occupancy.info.width) == shape
    cells = np.asarray(occupancy.data, np.int8).reshape(shape)
    assert np.array_equal(cells == -1, ~known)
    assert np.array_equal(cells, offline_occupancy(tmp_path / "off" / "grid_map.mcap", shape))
    # Each frame's map has more observed cells than the one before.
    observed = [np.count_nonzero(~np.isnan(grid_layer(g, "occupancy", shape))) for g, _ in maps]
    assert observed == sorted(observed) and observed[0] < observed[-1], observed

    assert next_view.header.frame_id == "world"
    q = next_view.pose.orientation
    assert abs(np.linalg.norm([q.x, q.y, q.z, q.w]) - 1) < 1e-6
    report = json.load(open(tmp_path / "live" / "report.json"))
    assert report["frames"] == 3 and report["warnings"] == len(warnings)
    assert all(f["latency_ms"] > 0 for f in report["per_frame"])
