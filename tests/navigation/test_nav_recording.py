"""Recordings of a run: the GIF has a frame per plan, the MCAP reads back with Foxglove's
protobuf schemas and holds the scans, paths, route and map of the run."""

import imageio.v3 as iio
import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.reader import make_reader

from mtgnav.navigation import NavConfig, navigate
from mtgnav.navigation.benchmark import make_planner
from mtgnav.navigation.foxglove import TOPICS, McapConfig, write_mcap
from mtgnav.navigation.render import GifConfig, render_gif


@pytest.fixture(scope="module")
def recorded(lane):
    run = navigate(lane, make_planner("geometric", lane), (5.0, 6.0, 0.0), (20.0, 6.0),
                   NavConfig(min_timeout=30.0), 0, record=True)  # fmt: skip
    assert run.scans and run.plans
    return run


def test_the_gif_has_a_frame_per_plan_and_a_closing_frame(lane, recorded, tmp_path):
    cfg = GifConfig(fps=2.0, dpi=30)
    n = render_gif(recorded, lane, (20.0, 6.0), tmp_path / "run.gif", "geometric", cfg)
    frames = iio.imread(tmp_path / "run.gif", index=None)
    assert len(frames) == n == len(recorded.plans) + 1  # and the end
    assert frames[0].shape[-1] == 3


def read_mcap(path) -> tuple[dict[str, str], dict[str, list]]:
    """(topic -> schema name, topic -> decoded messages) of a protobuf MCAP, decoded with the
    FileDescriptorSet each schema carries."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schema_of = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert all(c.message_encoding == "protobuf" for c in summary.channels.values())
        classes = {}
        for schema in summary.schemas.values():
            assert schema.encoding == "protobuf"
            pool = descriptor_pool.DescriptorPool()
            for proto in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
                pool.Add(proto)
            classes[schema.id] = message_factory.GetMessageClass(
                pool.FindMessageTypeByName(schema.name)
            )
        messages: dict[str, list] = {}
        for _, channel, message in reader.iter_messages():
            msg = classes[channel.schema_id].FromString(message.data)
            messages.setdefault(channel.topic, []).append(msg)
    return schema_of, messages


def test_the_mcap_reads_back_with_foxglove_schemas(lane, recorded, tmp_path):
    cfg = McapConfig(max_points=500)
    counts = write_mcap(recorded, lane, (20.0, 6.0), tmp_path / "run.mcap", cfg)
    schema_of, messages = read_mcap(tmp_path / "run.mcap")
    assert schema_of == TOPICS
    assert {t: len(m) for t, m in messages.items()} == counts
    assert len(messages["/lidar"]) == len(recorded.scans)
    assert len(messages["/paths"]) == len(recorded.plans)
    # the first cloud: every n-th return of the first scan, x y z intensity as float32
    cloud = messages["/lidar"][0]
    pts = np.frombuffer(cloud.data, "<f4").reshape(-1, 4)
    scan = recorded.scans[0].points
    stride = -(-len(scan) // 500)
    assert np.array_equal(pts, scan[::stride])
    assert cloud.point_stride == 16 and [f.name for f in cloud.fields][:3] == list("xyz")
    # the map: a grid of class and colour bytes covering the world
    grid = messages["/map"][0]
    assert len(grid.data) == grid.row_stride * (len(grid.data) // grid.row_stride)
    assert grid.column_count * grid.cell_size.x == pytest.approx(40.0)
    # paths in the map frame: the chosen one is the thick line, and it starts at the robot
    first = messages["/paths"][0].entities[0].lines
    chosen = max(first, key=lambda line: line.thickness)
    start = chosen.points[0]
    assert (start.x, start.y) == pytest.approx(tuple(recorded.plans[0].pose[:2]))
    # the route at the last plan: every pose_stride-th pose driven so far
    last = recorded.plans[-1]
    upto = recorded.poses[recorded.times <= last.t][:: cfg.pose_stride]
    route = messages["/route"][-1].poses
    assert len(route) == len(upto) and route[-1].position.x == pytest.approx(upto[-1][0])
    assert messages["/plan"][0].message.startswith(f"t={recorded.plans[0].t:.1f}s")

    # the true pose as a transform map -> base_link
    tf = [m for m in messages["/tf"] if m.child_frame_id == "base_link"]
    assert tf[0].translation.x == pytest.approx(5.0)
