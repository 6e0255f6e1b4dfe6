"""Frozen-trunk features, computed once per dataset and cached on disk.

The backbone does not train, so its output for an image never changes: every epoch, head,
target and repetition reads the same cached array. The cache lives in the dataset's
``features/`` folder as ``<key>.npy`` (float16, rows in the order asked) and ``<key>.json``;
the key hashes everything the features depend on: the dataset's manifest, the images asked
for, the backbone, its weights file, the preprocessing, the input size and where the trunk
ends. An interrupted extraction resumes where it stopped.

The trunk runs on the device asked for, under autocast where mixed precision is on (float16
on CUDA: the cache holds float16 either way). On CUDA the images are decoded by loader
worker processes into pinned memory, in batches of `CUDA_BATCH`, so the GPU does not wait
on PNG decoding; on the CPU they are decoded in this process (its cores run the trunk).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from filelock import FileLock
from tqdm import tqdm

from estimator.data.dataset import MANIFEST, Dataset
from estimator.data.images import load_image
from estimator.device import autocast, mixed_precision, resolve_device
from estimator.files import file_sha256, write_json
from estimator.model.backbones import backbone_spec, preprocess

CACHE_DIR = "features"
CACHE_FORMAT = 1
AUGMENT_KIND = "perturb.augment v1"  # bump when `perturb.augment` changes
BATCH = 8  # fastest per image for EfficientNet-Lite0 on 2 cores (batch 64 was slower)
CUDA_BATCH = 64  # a GPU wants large batches; 64 images of 224×168 take 29 MB as float32


@dataclass(frozen=True)
class TrunkKey:
    """What a trunk's features depend on, besides the images.

    backbone: one of `backbones.backbone_names()`; weights_sha256: the weights file's content hash;
    input_size: (width, height) px the network takes (images of another size are resized);
    tail_blocks: backbone blocks left out of the trunk (trained by fine-tuning).
    """

    backbone: str
    weights_sha256: str
    input_size: tuple[int, int]
    tail_blocks: int
    augment: tuple[int, int] | None = None  # (seed, copy) of `perturb.augment`; None: as is

    def to_dict(self) -> dict:
        d = {
            "backbone": self.backbone,
            "preprocessing": backbone_spec(self.backbone).preprocessing,
            "weights_sha256": self.weights_sha256,
            "input_size": list(self.input_size),
            "tail_blocks": self.tail_blocks,
        }
        if self.augment is not None:  # (absent otherwise: earlier caches keep their keys)
            d["augment"] = {"kind": AUGMENT_KIND, "seed": self.augment[0], "copy": self.augment[1]}
        return d


def cache_key(dataset: Dataset, files: Sequence[str], key: TrunkKey) -> str:
    """The cache entry's name: a hash of the dataset, the files in order and the trunk."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": CACHE_FORMAT, **key.to_dict()}, sort_keys=True).encode())
    h.update(file_sha256(dataset.folder / MANIFEST).encode())
    h.update("\n".join(files).encode())
    return h.hexdigest()[:24]


def cached_features(dataset: Dataset, files: Sequence[str], key: TrunkKey) -> np.ndarray | None:
    """What `trunk_features` would return for these inputs if it is cached already, else None
    (nothing is computed)."""
    return _complete(dataset.folder / CACHE_DIR, cache_key(dataset, files, key), len(files))


def trunk_features(
    dataset: Dataset,
    files: Sequence[str],
    trunk: torch.nn.Module,
    key: TrunkKey,
    *,
    progress: bool = True,
    device: str | torch.device = "auto",
    amp: bool | None = None,
) -> np.ndarray:
    """Features of `trunk` for the dataset images `files` (relative paths), in that order.

    Returns a read-only float16 memory map of shape (len(files), C, h, w). Computed on first
    use and cached in DATASET/features/; a later call with the same inputs reads the cache,
    and one interrupted part way resumes after the last batch written. The trunk runs on
    `device` with `amp` as for `device.mixed_precision` (on CUDA by default), and is back on
    its own device afterwards.
    """
    dev = resolve_device(device)
    folder = dataset.folder / CACHE_DIR
    name = cache_key(dataset, files, key)
    cached = _complete(folder, name, len(files))
    if cached is not None:
        return cached
    folder.mkdir(exist_ok=True)
    # Two runs on one dataset (two trainings side by side) would write the same entry: the
    # second waits for the first, then reads what it wrote.
    with FileLock(folder / f"{name}.lock"):
        cached = _complete(folder, name, len(files))
        if cached is not None:
            return cached
        with _placed(trunk, dev):
            _extract(dataset, files, trunk, key, folder, name, progress, dev,
                     mixed_precision(dev, amp))  # fmt: skip
    return np.load(folder / f"{name}.npy", mmap_mode="r")


def _complete(folder: Path, name: str, count: int) -> np.ndarray | None:
    """The finished cache entry `name` of `count` rows, or None."""
    data_path = folder / f"{name}.npy"
    if _read_meta(folder / f"{name}.json").get("complete") and data_path.is_file():
        arr = np.load(data_path, mmap_mode="r")
        if arr.shape[0] == count:
            return arr
    return None


def _extract(
    dataset: Dataset,
    files: Sequence[str],
    trunk: torch.nn.Module,
    key: TrunkKey,
    folder: Path,
    name: str,
    progress: bool,
    device: torch.device,
    dtype: torch.dtype | None,
) -> None:
    """Compute the entry, continuing after the last batch an interrupted run wrote."""
    data_path, meta_path = folder / f"{name}.npy", folder / f"{name}.json"
    meta = _read_meta(meta_path)
    trunk = trunk.eval()
    images = _Images(dataset.folder, list(files), key)
    first = _run(trunk, images[0][None], device, dtype)
    shape = (len(files), *first.shape[1:])
    done = int(meta.get("done", 0)) if data_path.is_file() else 0
    if done and tuple(np.load(data_path, mmap_mode="r").shape) != shape:
        done = 0
    if done:
        arr = np.load(data_path, mmap_mode="r+")
    else:
        arr = np.lib.format.open_memmap(data_path, mode="w+", dtype=np.float16, shape=shape)
    info = {"key": key.to_dict(), "dataset": str(dataset.folder), "count": len(files)}
    bar = tqdm(
        total=len(files), initial=done, desc=f"features {key.backbone}", unit="img",
        disable=not progress, leave=False,
    )  # fmt: skip
    with bar:
        for start, batch in _batches(images, done, device):
            arr[start : start + len(batch)] = _run(trunk, batch, device, dtype)
            arr.flush()
            _write_meta(meta_path, {**info, "done": start + len(batch), "complete": False})
            bar.update(len(batch))
    del arr
    _write_meta(meta_path, {**info, "done": len(files), "complete": True})


class _Images(torch.utils.data.Dataset):
    """Row i of an entry: image `files[i]` decoded, resized to the key's input size,
    perturbed for an augmented copy (from a generator of its seed, copy and row, so a resumed
    extraction is the same) and preprocessed: float32 3×H×W. Plain data, so that loader
    workers (spawned on Windows) can take it."""

    def __init__(self, folder: Path, files: list[str], key: TrunkKey) -> None:
        self.folder, self.files, self.key = folder, files, key

    def __len__(self) -> int:
        return len(self.files)

    def __getitem__(self, i: int) -> torch.Tensor:
        image = load_image(self.folder / self.files[i], self.key.input_size)
        if self.key.augment is not None:
            from estimator.data.perturb import augment

            seed, copy = self.key.augment
            image = augment(image, np.random.default_rng([seed, copy, i]))
        return preprocess(self.key.backbone, image[None])[0]


def _batches(
    images: _Images, done: int, device: torch.device
) -> Iterator[tuple[int, torch.Tensor]]:
    """(first row, batch) of the rows from `done` on: decoded here in batches of `BATCH` on
    the CPU; on CUDA by loader workers into pinned memory, in batches of `CUDA_BATCH`."""
    if device.type != "cuda":
        for start in range(done, len(images), BATCH):
            stop = min(start + BATCH, len(images))
            yield start, torch.stack([images[i] for i in range(start, stop)])
        return
    rows = torch.utils.data.Subset(images, range(done, len(images)))
    workers = min(8, max(1, (os.cpu_count() or 2) - 1))
    loader = torch.utils.data.DataLoader(rows, batch_size=CUDA_BATCH, num_workers=workers,
                                         pin_memory=True)  # fmt: skip
    start = done
    for batch in loader:
        yield start, batch
        start += len(batch)


@torch.inference_mode()
def _run(
    trunk: torch.nn.Module, batch: torch.Tensor, device: torch.device, dtype: torch.dtype | None
) -> np.ndarray:
    """The trunk's float16 features of a preprocessed batch, run on `device`."""
    with autocast(device, dtype):
        out = trunk(batch.to(device, non_blocking=True))
    return out.float().cpu().numpy().astype(np.float16)


@contextlib.contextmanager
def _placed(module: torch.nn.Module, device: torch.device) -> Iterator[None]:
    """`module` on `device` for the block, then back where it was."""
    home = next(module.parameters(), torch.empty(0)).device
    module.to(device)
    try:
        yield
    finally:
        module.to(home)


def _read_meta(path: Path) -> dict:
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return {}  # absent or torn by an interruption: recompute
    return meta if isinstance(meta, dict) else {}


def _write_meta(path: Path, meta: dict) -> None:
    write_json(path, meta)
