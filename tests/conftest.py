import os

# Keep numba/torch thread pools small so the suite behaves on 2 cores.
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("NUMBA_NUM_THREADS", "2")

import numpy as np  # noqa: E402
import pypcd4  # noqa: E402
import pytest  # noqa: E402

from full_disk import full_disk  # noqa: E402, F401 - a fixture for every test
from mtgnav.data.builder import build_dataset, synth_specs  # noqa: E402
from mtgnav.data.config import DatasetConfig  # noqa: E402
from mtgnav.sensors.synthetic import box_observation  # noqa: E402
from mtgnav.spec import SensorSpec  # noqa: E402
from mtgnav.world.campus import CampusConfig  # noqa: E402
from scenes import POST, WALL, box_frame  # noqa: E402


def _tiny_config(**kw) -> DatasetConfig:
    """Small worlds, a coarse lidar (1 degree columns unless ``sensor`` is given) and few
    frames: a whole dataset in seconds."""
    return DatasetConfig(
        campus=CampusConfig(size_m=(80.0, 80.0)),
        sensor=kw.pop("sensor", SensorSpec(azimuth_resolution_deg=1.0)),
        frames_per_world=kw.pop("frames_per_world", 6),
        **kw,
    )


@pytest.fixture(scope="session")
def tiny_config():
    """Factory of small dataset configs (keyword arguments go to DatasetConfig)."""
    return _tiny_config


@pytest.fixture(scope="session")
def tiny_dataset(tmp_path_factory):
    """A 3-world dataset built once for the whole session (read-only for tests)."""
    out = tmp_path_factory.mktemp("tiny") / "ds"
    build_dataset(_tiny_config(seed=6), synth_specs(3, 6), out, workers=1, progress=False)
    return out


@pytest.fixture(scope="session")
def wall_obs():
    return box_observation([WALL], v=1.0, w=0.3)


@pytest.fixture(scope="session")
def post_obs():
    return box_observation([POST])


@pytest.fixture(scope="session")
def open_obs():
    return box_observation(np.zeros((0, 5)))


@pytest.fixture(scope="session")
def frames():
    """Three tiny frames: a block ahead (two gt arcs around it), open ground (three gt arcs),
    and a frame without ground truth."""
    return [
        box_frame([POST], [-45.0, 45.0], "post/0", v=1.0),
        box_frame([], [-40.0, 0.0, 40.0], "open/0"),
        box_frame([WALL], [], "walled/0"),
    ]


@pytest.fixture(scope="session")
def wall_pcd(tmp_path_factory):
    """A binary_compressed PCD file of the newest scan of a wall 6 m ahead (x y z only)."""
    obs = box_observation([(6.0, 7.0, -4.0, 4.0, 2.0)])
    scan = obs.ranges[-1]
    xyz = (obs.geometry.directions()[scan > 0] * scan[scan > 0, None]).astype(np.float32)
    path = tmp_path_factory.mktemp("pcd") / "wall.pcd"
    pc = pypcd4.PointCloud.from_points(xyz, ("x", "y", "z"), (np.float32,) * 3)
    pc.save(path, encoding=pypcd4.Encoding.BINARY_COMPRESSED)
    return path
