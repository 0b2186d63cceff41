"""One set of bag topics and frames: every config that reads or writes a bag extends ``Topics``."""

import dataclasses

import pytest

from mtgnav.bags import Topics
from mtgnav.config import ConfigError
from mtgnav.data.from_bag import FromBagConfig
from mtgnav.planning.replay import ReplayConfig
from mtgnav.simulation.record import RecordConfig

SHARED = {"cloud_topic", "odom_topic", "pose_topic", "map_frame", "base_frame"}


@pytest.mark.parametrize("cls", [FromBagConfig, ReplayConfig, RecordConfig])
def test_the_bag_configs_take_their_topics_and_frames_from_topics(cls):
    assert issubclass(cls, Topics) and set(Topics.names()) == SHARED
    cfg, base = cls(), Topics()
    for name in {"cloud_topic", "odom_topic", "base_frame"}:
        assert getattr(cfg, name) == getattr(base, name), name
    with pytest.raises(ConfigError, match=rf"{cls.__name__}.base_frame must name a frame"):
        dataclasses.replace(cfg, base_frame="")


def test_only_replay_goes_without_poses_by_default():
    assert FromBagConfig().pose_topic == RecordConfig().pose_topic == Topics().pose_topic
    assert ReplayConfig().pose_topic is None  # poses only with --goal-map
    with pytest.raises(ConfigError, match="RecordConfig.map_frame"):
        RecordConfig(map_frame=None)
