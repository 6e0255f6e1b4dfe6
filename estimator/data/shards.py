"""Joining the shards of a collection (``collect --shard K/N``) into one dataset."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from estimator.data.collect import identity
from estimator.data.dataset import DatasetError, open_dataset, write_dataset_json, write_manifest


def merge(shards: list[str | Path], out: str | Path) -> int:
    """Merge complete shard datasets into `out`; returns the number of images.

    The shards must come from the same scene, sampling and image settings, be of the same
    split N and hold each of the parts 1…N exactly once. Images are hard-linked where the
    file system allows, copied otherwise. The result equals the unsharded collection.
    """
    parts = [open_dataset(p) for p in shards]
    first = parts[0].info.raw
    n = (first["sampling"].get("shard") or [None, None])[1]
    if n is None:
        raise DatasetError(f"{parts[0].folder}: not a shard (collected without --shard)")
    ks = []
    for part in parts:
        shard = part.info.raw["sampling"].get("shard")
        for key in ("image", "renderer", "attitude", "supersample", "keep_ambiguous"):
            if identity(part.info.raw, key) != identity(first, key):  # absent: the old default
                raise DatasetError(f"{part.folder}: {key} differs from {parts[0].folder}'s")
        if part.info.scene_hash != parts[0].info.scene_hash:
            raise DatasetError(f"{part.folder}: scene differs from {parts[0].folder}'s")
        spec = {k: v for k, v in part.info.raw["sampling"].items() if k != "shard"}
        if spec != {k: v for k, v in first["sampling"].items() if k != "shard"}:
            raise DatasetError(f"{part.folder}: sampling differs from {parts[0].folder}'s")
        if not shard or shard[1] != n:
            raise DatasetError(f"{part.folder}: shard {shard}, expected one of N = {n}")
        ks.append(shard[0])
    if sorted(ks) != list(range(1, n + 1)):
        missing = sorted(set(range(1, n + 1)) - set(ks))
        twice = sorted({k for k in ks if ks.count(k) > 1})
        raise DatasetError(f"shards do not make the whole: missing {missing}, twice {twice}")
    folder = Path(out)
    if folder.exists() and any(folder.iterdir()):
        raise DatasetError(f"{folder}: not empty; merge into a new directory")
    folder.mkdir(parents=True, exist_ok=True)
    rows = []
    for part in parts:
        for row in part.rows:
            target = folder / row.file
            target.parent.mkdir(parents=True, exist_ok=True)
            try:
                os.link(part.folder / row.file, target)
            except FileExistsError:
                raise DatasetError(f"{part.folder}: image {row.file} is in two shards") from None
            except OSError:  # another file system, or one without hard links
                with (part.folder / row.file).open("rb") as src, target.open("xb") as dst:
                    shutil.copyfileobj(src, dst)
            rows.append(row)
    rows.sort(key=lambda r: r.index)
    write_manifest(folder, rows)
    info = dict(first)
    info["sampling"] = {**first["sampling"], "shard": None}
    info["poses"] = sum(p.info.raw["poses"] for p in parts)
    info["counts"] = {
        "images": len(rows),
        "ambiguous": sum(r.ambiguous for r in rows),
        "spots": len({(r.ix, r.iy) for r in rows}) if not info["sampling"]["random"] else len(rows),
    }
    info["merged_from"] = [str(p.folder.resolve()) for p in parts]
    info["ambiguity"] = {"rule": first["ambiguity"]["rule"]}
    write_dataset_json(folder, info)
    return len(rows)
