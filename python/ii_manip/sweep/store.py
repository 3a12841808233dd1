"""On-disk layout of a sweep: a manifest plus one Parquet part per finished chunk.

::

    DIR/manifest.json                 full configuration (written once, atomically)
    DIR/parts/part-000000.parquet     rows of chunk 0 (every controller), written atomically
    DIR/parts/part-000001.parquet     ...

A part exists only once its chunk is complete: it is written under a hidden temporary name and
renamed into place (``os.replace`` is atomic on POSIX), so a crash at any moment leaves either
the whole part or none of it. Each part carries the configuration digest and its index range in
its Parquet key-value metadata and is checked against the manifest when a sweep resumes, so
parts of another sweep are never mixed in. ``pandas.read_parquet("DIR/parts")`` reads the
table directly.
"""

from __future__ import annotations

import json
import os
import uuid
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .columns import table_columns
from .config import config_differences, config_hash

__all__ = [
    "MANIFEST",
    "PARTS",
    "SweepConfigError",
    "chunk_ranges",
    "open_store",
    "write_part",
    "finished_chunks",
    "read_part",
    "read_manifest",
]

MANIFEST = "manifest.json"
PARTS = "parts"
_META_KEY = b"ii_manip.sweep"


class SweepConfigError(ValueError):
    """A sweep directory holds a different configuration than the one requested."""


def chunk_ranges(n: int, chunk_size: int) -> list[tuple[int, int]]:
    """Half-open sample index ranges of the chunks of a sweep of ``n`` samples."""
    return [(start, min(start + chunk_size, n)) for start in range(0, n, chunk_size)]


def part_path(directory: Path, chunk: int) -> Path:
    return directory / PARTS / f"part-{chunk:06d}.parquet"


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)


def read_manifest(directory: str | os.PathLike[str]) -> dict[str, Any]:
    """The manifest of a sweep directory (raises FileNotFoundError if there is none)."""
    with open(Path(directory) / MANIFEST, encoding="utf-8") as fh:
        return json.load(fh)


def open_store(
    directory: str | os.PathLike[str], config: dict[str, Any], *, resume: bool, version: str
) -> Path:
    """Prepare ``directory`` for a sweep with ``config``.

    A new or empty directory gets a manifest. An existing sweep is accepted only with
    ``resume=True`` and an identical configuration; leftover temporary files of an interrupted
    write are removed.

    Raises
    ------
    FileExistsError
        The directory holds a sweep and ``resume`` is false.
    SweepConfigError
        ``resume`` is true but the stored configuration differs.
    """
    path = Path(directory)
    path.mkdir(parents=True, exist_ok=True)
    (path / PARTS).mkdir(exist_ok=True)
    manifest_file = path / MANIFEST
    if manifest_file.exists():
        if not resume:
            raise FileExistsError(
                f"{path} already holds a sweep: pass resume=True (CLI: --resume) to continue it, "
                "or choose another directory"
            )
        stored = read_manifest(path)
        diffs = config_differences(stored["config"], config)
        if diffs:
            raise SweepConfigError(
                f"cannot resume the sweep in {path}: its configuration differs from the one "
                "requested:\n  " + "\n  ".join(diffs)
            )
        if stored.get("ii_manip_version") != version:
            warnings.warn(
                f"resuming a sweep started with ii_manip {stored.get('ii_manip_version')} "
                f"under ii_manip {version}",
                stacklevel=3,
            )
        for tmp in (path / PARTS).glob(".*.tmp"):
            tmp.unlink()
    else:
        if any(p for p in (path / PARTS).iterdir()):
            raise FileExistsError(f"{path / PARTS} has files but no manifest: refusing to mix")
        manifest = {
            "config": config,
            "config_hash": config_hash(config),
            "ii_manip_version": version,
        }
        _atomic_write_bytes(manifest_file, json.dumps(manifest, indent=2).encode())
    return path


def _arrow_table(columns: dict[str, np.ndarray], controllers: list[str], meta: dict[str, Any]):
    import pyarrow as pa

    arrays = {}
    for name, values in columns.items():
        if name == "controller":
            arrays[name] = pa.DictionaryArray.from_arrays(
                pa.array(values, type=pa.int8()), pa.array(controllers, type=pa.string())
            )
        else:
            arrays[name] = pa.array(values)
    table = pa.table(arrays)
    return table.replace_schema_metadata({_META_KEY: json.dumps(meta).encode()})


def write_part(
    directory: Path,
    chunk: int,
    start: int,
    stop: int,
    columns: dict[str, np.ndarray],
    config: dict[str, Any],
) -> Path:
    """Write the rows of one finished chunk atomically."""
    import pyarrow.parquet as pq

    meta = {"chunk": chunk, "start": start, "stop": stop, "config_hash": config_hash(config)}
    table = _arrow_table(columns, config["controllers"], meta)
    final = part_path(directory, chunk)
    tmp = final.with_name(f".{final.name}.{uuid.uuid4().hex}.tmp")
    # Dictionary encoding only where values repeat by design: pyarrow's default tries it on
    # every column first, which for float columns of distinct values halves the write speed
    # and saves nothing.
    pq.write_table(table, tmp, use_dictionary=["controller"])
    os.replace(tmp, final)
    return final


def _part_meta(file: Path) -> dict[str, Any] | None:
    import pyarrow.parquet as pq

    try:
        md = pq.read_metadata(file)
    except Exception:  # an unreadable part is treated as missing and recomputed
        return None
    kv = md.metadata or {}
    if _META_KEY not in kv:
        return None
    meta = json.loads(kv[_META_KEY])
    meta["num_rows"] = md.num_rows
    meta["columns"] = tuple(md.schema.to_arrow_schema().names)
    return meta


def finished_chunks(directory: Path, config: dict[str, Any]) -> set[int]:
    """Indices of the chunks whose parts are present and valid for ``config``.

    A part that cannot be read, or that does not match the chunk layout or the table's columns
    (such as a part written before its sweep's table had a load-estimate column), is deleted
    (it will be recomputed); a part of another configuration is an error.
    """
    ranges = chunk_ranges(config["n"], config["chunk_size"])
    n_ctrl = len(config["controllers"])
    digest = config_hash(config)
    columns = set(table_columns(config))
    done: set[int] = set()
    for file in sorted((directory / PARTS).glob("part-*.parquet")):
        try:
            chunk = int(file.stem.split("-")[1])
        except (IndexError, ValueError):
            continue
        meta = _part_meta(file)
        if meta is not None and meta.get("config_hash") != digest:
            raise SweepConfigError(f"{file} belongs to another sweep configuration")
        valid = (
            meta is not None
            and 0 <= chunk < len(ranges)
            and meta.get("chunk") == chunk
            and (meta.get("start"), meta.get("stop")) == ranges[chunk]
            and meta["num_rows"] == (ranges[chunk][1] - ranges[chunk][0]) * n_ctrl
            and set(meta["columns"]) == columns
        )
        if valid:
            done.add(chunk)
        else:
            warnings.warn(f"discarding invalid sweep part {file}", stacklevel=2)
            file.unlink()
    return done


def read_part(directory: Path, chunk: int, config: dict[str, Any]) -> dict[str, np.ndarray]:
    """Columns of one part as numpy arrays (``controller`` as int8 codes of the config)."""
    import pyarrow.parquet as pq

    table = pq.read_table(part_path(directory, chunk))
    out: dict[str, np.ndarray] = {}
    for name in table.column_names:
        col = table.column(name).combine_chunks()
        if name == "controller":
            names = col.dictionary.to_pylist()
            lookup = np.array([config["controllers"].index(s) for s in names], dtype=np.int8)
            out[name] = lookup[col.indices.to_numpy(zero_copy_only=False)]
        else:
            out[name] = col.to_numpy(zero_copy_only=False)
    return out
