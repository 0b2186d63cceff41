"""ROS bags without ROS: read clouds, odometry and poses; write clouds, paths and markers.

Built on ``rosbags`` (pure Python): ROS 1 ``.bag`` files and ROS 2 bags in sqlite3 or MCAP
storage. This layer sits above ``sensors`` and knows nothing of planners or datasets:
``planning.replay`` (``mtgnav bag plan``) and ``data.from_bag`` (``mtgnav data from-bag``)
build on it.
"""

from mtgnav.bags.errors import BagError
from mtgnav.bags.io import BAG_FORMATS, BagReader, BagWriter, Cloud, Series, Topic, bag_format
from mtgnav.bags.messages import (
    CLOUD_TYPES,
    MARKERS_TYPE,
    ODOMETRY_TYPES,
    PATH_TYPE,
    POSE_TYPES,
    decode_pointcloud2,
    encode_pointcloud2,
    marker_paths,
    markers_msg,
    odometry_msg,
    path_msg,
    points_to_structured,
    pose_msg,
)
from mtgnav.bags.topics import Topics

__all__ = [
    "BAG_FORMATS",
    "CLOUD_TYPES",
    "MARKERS_TYPE",
    "ODOMETRY_TYPES",
    "PATH_TYPE",
    "POSE_TYPES",
    "BagError",
    "BagReader",
    "BagWriter",
    "Cloud",
    "Series",
    "Topic",
    "Topics",
    "bag_format",
    "decode_pointcloud2",
    "encode_pointcloud2",
    "marker_paths",
    "markers_msg",
    "odometry_msg",
    "path_msg",
    "points_to_structured",
    "pose_msg",
]
