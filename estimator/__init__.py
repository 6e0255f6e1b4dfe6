"""The CNN pose estimator: datasets (collection, format), and later training and inference."""

from estimator.dataset import DEFAULT_SIZE, Dataset, DatasetError, Row, open_dataset
from estimator.freespace import FREE_SPACE_RULE, FreeSpace, free_space
from estimator.sampling import PRESETS, PoseJob, SamplingSpec, make_spec, poses


def __getattr__(name: str):
    # These need PyBullet: imported when used, so reading datasets does not start it.
    if name == "collect":
        from estimator.collect import collect

        return collect
    if name == "AmbiguityJudge":
        from estimator.ambiguity import AmbiguityJudge

        return AmbiguityJudge
    if name == "merge":
        from estimator.shards import merge

        return merge
    raise AttributeError(f"module 'estimator' has no attribute {name!r}")


__all__ = [
    "DEFAULT_SIZE",
    "FREE_SPACE_RULE",
    "PRESETS",
    "AmbiguityJudge",
    "Dataset",
    "DatasetError",
    "FreeSpace",
    "PoseJob",
    "Row",
    "SamplingSpec",
    "collect",
    "free_space",
    "make_spec",
    "merge",
    "open_dataset",
    "poses",
]
