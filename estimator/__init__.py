"""The pose estimator, in the stages a pose goes through: datasets (`data`), the network
(`model`), the marker methods (`markers`), training (`training`), evaluation and reports
(`evaluation`), and the pose filter (`tracking`); the root modules hold what they all use
(the estimate and the estimators' interface, the metrics, the option names). May import
scenes; never bridge, sim or pascal."""

from estimator.data.dataset import (
    DEFAULT_SIZE,
    Dataset,
    DatasetError,
    DatasetInfo,
    Row,
    open_dataset,
)
from estimator.data.freespace import FREE_SPACE_RULE, FreeSpace, free_space
from estimator.data.sampling import DATASET_PRESETS, PoseJob, SamplingSpec, make_spec, poses


def __getattr__(name: str):
    # These need PyBullet: imported when used, so reading datasets does not start it.
    if name == "collect":
        from estimator.data.collect import collect

        return collect
    if name == "AmbiguityJudge":
        from estimator.data.ambiguity import AmbiguityJudge

        return AmbiguityJudge
    if name == "merge":
        from estimator.data.shards import merge

        return merge
    if name in ("Estimate", "Estimator", "TrainedOn"):
        import estimator.estimate as estimate

        return getattr(estimate, name)
    # These need PyTorch.
    if name == "PoseEstimator":
        import estimator.model.inference as inference

        return getattr(inference, name)
    if name == "train":
        from estimator.training.train import train

        return train
    if name == "TrainConfig":
        from estimator.training.config import TrainConfig

        return TrainConfig
    if name == "evaluate":
        from estimator.evaluation.evaluate import evaluate

        return evaluate
    raise AttributeError(f"module 'estimator' has no attribute {name!r}")


__all__ = [
    "DATASET_PRESETS",
    "DEFAULT_SIZE",
    "FREE_SPACE_RULE",
    "AmbiguityJudge",
    "Dataset",
    "DatasetError",
    "DatasetInfo",
    "Estimate",
    "Estimator",
    "FreeSpace",
    "PoseEstimator",
    "PoseJob",
    "Row",
    "SamplingSpec",
    "TrainConfig",
    "TrainedOn",
    "collect",
    "evaluate",
    "free_space",
    "make_spec",
    "merge",
    "open_dataset",
    "poses",
    "train",
]
