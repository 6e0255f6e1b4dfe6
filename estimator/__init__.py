"""The CNN pose estimator: datasets (collection, format), training, evaluation, inference."""

from estimator.data.dataset import DEFAULT_SIZE, Dataset, DatasetError, Row, open_dataset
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
    if name == "Estimate":
        from estimator.estimate import Estimate

        return Estimate
    # These need PyTorch.
    if name == "PoseEstimator":
        import estimator.model.inference as inference

        return getattr(inference, name)
    if name in ("train", "TrainConfig"):
        import estimator.training.train as training

        return getattr(training, name)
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
    "Estimate",
    "FreeSpace",
    "PoseEstimator",
    "PoseJob",
    "Row",
    "SamplingSpec",
    "TrainConfig",
    "collect",
    "evaluate",
    "free_space",
    "make_spec",
    "merge",
    "open_dataset",
    "poses",
    "train",
]
