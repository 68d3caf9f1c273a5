"""The boundary between Flower and the falltool binary: arrays in and out as .npy files,
falltool run as a subprocess. No numerics happen here."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
from flwr.app import Array, ArrayRecord, Context

# np.save's serialisation, the only one falltool reads.
NUMPY_STYPE = "numpy.ndarray"


class FalltoolError(RuntimeError):
    """falltool refused the step or could not be run; the message says why."""


def binary(context: Context) -> str:
    """The falltool binary: the SuperNode's node-config `falltool`, else the run config's."""
    return str(context.node_config.get("falltool") or context.run_config["falltool"])


def write_arrays(record: ArrayRecord, folder: Path) -> None:
    """Writes each array of `record` to folder/NAME.npy (its np.save bytes, unchanged)."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, array in record.items():
        if "/" in name or name.startswith("."):
            raise FalltoolError(f"array name {name!r} is not a falltool tensor name")
        if array.stype != NUMPY_STYPE:
            raise FalltoolError(
                f"array {name!r} is serialised as {array.stype!r}; falltool reads "
                f"{NUMPY_STYPE!r} (np.save) only"
            )
        (folder / f"{name}.npy").write_bytes(array.data)


def read_arrays(folder: Path, names: list[str] | None = None) -> ArrayRecord:
    """folder/NAME.npy as an ArrayRecord, in the order of `names` (default: sorted)."""
    if names is None:
        names = sorted(p.stem for p in folder.glob("*.npy"))
    if not names:
        raise FalltoolError(f"{folder}: no .npy arrays")
    arrays = {}
    for name in names:
        path = folder / f"{name}.npy"
        if not path.is_file():
            raise FalltoolError(f"{path}: missing (the reply must carry every tensor)")
        arrays[name] = Array(np.load(path, allow_pickle=False))
    return ArrayRecord(arrays)


def run(falltool: str, args: list[str]) -> None:
    """Runs `falltool ARGS --quiet`; a failure raises FalltoolError with falltool's message."""
    command = [falltool, *args, "--quiet"]
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as err:
        raise FalltoolError(f"cannot run {falltool!r}: {err}") from err
    if done.returncode == 0:
        return
    if done.returncode < 0:
        status = f"was killed by signal {-done.returncode}"
    else:
        status = f"exited with status {done.returncode}"
    message = done.stderr.strip() or "(no message)"
    raise FalltoolError(f"falltool {args[0]} {status}: {message}")


def read_json(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))
