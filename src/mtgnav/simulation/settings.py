"""How worlds are raised and sensed (``WorldConfig``): the settings a dataset and the navigation
benchmark share, declared once. ``data.config.DatasetConfig`` and
``navigation.world.WorldSettings`` extend it with their own settings, so the benchmark on a
dataset's test worlds reads these from the dataset's manifest under the same names."""

from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Any

from mtgnav.config import ConfigError
from mtgnav.sensors.lidar import LidarConfig
from mtgnav.spec import SensorSpec, TaskSpec
from mtgnav.world.campus import CampusConfig
from mtgnav.world.people import PeopleConfig
from mtgnav.world.scene import SceneConfig


@dataclass
class WorldConfig:
    """The task (what a good path is), the sensor, the campus generator, the pedestrians, the
    3D scene and the lidar's error model of the worlds a robot drives in."""

    task: TaskSpec = field(default_factory=TaskSpec)
    sensor: SensorSpec = field(default_factory=SensorSpec)
    campus: CampusConfig = field(default_factory=CampusConfig)
    people: PeopleConfig = field(default_factory=PeopleConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    lidar: LidarConfig = field(default_factory=LidarConfig)

    def __post_init__(self) -> None:
        for f in fields(WorldConfig):
            want = _TYPES[f.name]
            if not isinstance(getattr(self, f.name), want):
                raise ConfigError(
                    f"WorldConfig.{f.name} must be a {want.__name__}, "
                    f"got {type(getattr(self, f.name)).__name__}"
                )

    @staticmethod
    def part_of(settings: dict[str, Any]) -> dict[str, Any]:
        """The WorldConfig keys of plain settings (a manifest's ``settings``) that are there."""
        return {f.name: settings[f.name] for f in fields(WorldConfig) if f.name in settings}


_TYPES = {
    "task": TaskSpec,
    "sensor": SensorSpec,
    "campus": CampusConfig,
    "people": PeopleConfig,
    "scene": SceneConfig,
    "lidar": LidarConfig,
}
