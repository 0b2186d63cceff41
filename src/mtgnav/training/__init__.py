"""Training the trajectory generator: the run config, checkpoints and the training loop.

- ``config``: ``TrainConfig`` (nests ``ModelConfig`` and ``LossConfig``), ``config_for_variant``,
  ``load_train_config``;
- ``checkpoint``: ``save_checkpoint``, ``load_checkpoint`` (``models.checkpoint.load_model``
  plus the TrainConfig), ``load_weights``, ``CheckpointError``;
- ``loop``: ``train``, ``train_from_args`` (what ``mtgnav train`` runs), ``TrainResult``,
  ``TrainingDiverged``; ``distributed`` (ranks, devices, collectives), ``rng`` (seeding and RNG
  states as tensors) and ``logs`` (metrics.csv, TensorBoard) serve it.
"""

from mtgnav.training.checkpoint import (
    CheckpointError,
    CheckpointMeta,
    DatasetInfo,
    load_checkpoint,
    load_weights,
    read_meta,
    save_checkpoint,
)
from mtgnav.training.config import TrainConfig, config_for_variant, load_train_config
from mtgnav.training.loop import TrainingDiverged, TrainResult, train, train_from_args

__all__ = [
    "CheckpointError",
    "CheckpointMeta",
    "DatasetInfo",
    "TrainConfig",
    "TrainResult",
    "TrainingDiverged",
    "config_for_variant",
    "load_checkpoint",
    "load_train_config",
    "load_weights",
    "read_meta",
    "save_checkpoint",
    "train",
    "train_from_args",
]
