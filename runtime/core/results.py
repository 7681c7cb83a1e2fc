"""Result files: ``.npz`` archives of arrays plus one JSON metadata entry, written atomically.

Every result, checkpoint and ensemble of the runtime is stored this way, loadable with
``allow_pickle=False``; the metadata records the model, its SHA-256, the parameters, the
seed and the code version.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np


def save_npz(path: Path, arrays: dict, info: dict) -> None:
    """np.savez to a temporary file in the same folder, then rename: never a half-written file."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".npz")
    os.close(fd)
    try:
        np.savez(tmp, metadata=np.array(json.dumps(info, sort_keys=True)), **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def load_npz(path: str | Path, names) -> tuple[dict[str, np.ndarray], dict]:
    """The named arrays and the metadata of a file written by :func:`save_npz`.

    Raises OSError, ValueError, KeyError or json.JSONDecodeError on an unusable file; callers
    turn those into their own one-line error."""
    with np.load(path, allow_pickle=False) as data:
        info = json.loads(str(data["metadata"]))
        return {k: data[k] for k in names}, info
