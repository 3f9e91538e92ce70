"""mfea-rl from Python: evolve logs as Arrow tables, pipelines run as the command line runs
them, replayed policies, and the built-in environments as a Gymnasium vector env
(`mfea_rl.vector`).

Every function raises `mfea_rl.Error` (`mfea_rl.LogError` for a damaged, truncated or foreign
log) with the message the command line gives for the same input.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Iterator, Sequence

import numpy as np
import pyarrow as pa

from . import _native
from ._native import Error, Interrupted, LogError

__all__ = [
    "Error",
    "Interrupted",
    "LogError",
    "PartialLogWarning",
    "Policy",
    "TOPICS",
    "iter_batches",
    "lineage",
    "policies",
    "read_log",
    "run_pipeline",
]
__version__ = _native.__version__

#: Every channel an evolve log can hold, in channel order.
TOPICS: tuple[str, ...] = tuple(_native.topics())

PathLike = str | os.PathLike


class PartialLogWarning(UserWarning):
    """A log read with `partial=True` stopped before its end; what it holds is complete."""


def read_log(path: PathLike, topics: Sequence[str] | None = None, partial: bool = False) -> dict:
    """The log's messages, one `pyarrow.Table` per channel (`"/genomes"`, ...), and under
    `"/run"` the run's header as a dict.

    Columns are the protobuf fields of `schemas/mfea_rl/v1/log.proto` (a repeated field a list
    column, a message field a struct column, an enum its value's name), after `log_time` and
    `sequence` of the MCAP message. `topics` chooses channels (`"genomes"` or `"/genomes"`);
    every channel is read by default, each a table even when empty. A log still being written
    or cut off is refused unless `partial`, which keeps its complete generations and warns
    with `PartialLogWarning`.
    """
    run, streams, cut = _native.read_log_tables(os.fspath(path), _topics(topics), partial)
    _warn_if_cut(path, cut)
    tables: dict = {"/run": pa.table(run).to_pylist()[0]}
    for topic, stream in streams:
        tables[topic] = pa.table(stream)
    return tables


def iter_batches(
    path: PathLike, topics: Sequence[str] | None = None, batch_size: int = 65536, partial: bool = False
) -> Iterator[tuple[str, pa.RecordBatch]]:
    """`(topic, pyarrow.RecordBatch)` pairs of at most `batch_size` rows, as the file is read:
    a log larger than memory is read a batch at a time. Channels as in `read_log`."""
    batches = _native.BatchIterator(os.fspath(path), _topics(topics), batch_size, partial)
    for topic, stream in batches:
        reader = pa.RecordBatchReader.from_stream(stream)
        for batch in reader:
            yield topic, batch
    _warn_if_cut(path, batches.cut())


def lineage(path: PathLike, genome_id: int) -> pa.Table:
    """The ancestry of `genome_id` in the log at `path`: one row per ancestor (the genome itself
    first, then by depth), with `parents`, `task`, `fitness` and `crosses_tasks`."""
    return pa.table(_native.lineage_table(os.fspath(path), int(genome_id)))


def run_pipeline(
    path: PathLike,
    out: PathLike | None = None,
    *,
    experiments: Sequence[str] = (),
    runs: Sequence[int] = (),
    force: bool = False,
    quiet: bool = False,
    compact_genes: bool = False,
    tensorboard: PathLike | None = None,
) -> str:
    """Runs a pipeline file's stages as `mfea-rl pipeline` does and returns its output folder.

    `out` defaults to the command's default (`out/<pipeline name>`); `experiments` and `runs`
    limit it to those experiments and run indices; `force`, `compact_genes` and `tensorboard`
    are the command's `--force`, `--compact-genes` and `--tensorboard DIR`. What the command
    prints goes to `sys.stderr` (in a notebook, the cell's output). Ctrl-C stops the runs after
    their generation and raises `mfea_rl.Interrupted` (a `KeyboardInterrupt`) saying what is
    kept; running again continues them.
    """
    if out is None:
        out = os.path.join("out", _native.pipeline_name(os.fspath(path)))
    _native.run_pipeline(
        os.fspath(path),
        os.fspath(out),
        [str(e) for e in experiments],
        [int(r) for r in runs],
        force,
        quiet,
        compact_genes,
        None if tensorboard is None else os.fspath(tensorboard),
    )
    return os.fspath(out)


class Policy:
    """A replayed policy: `policy(obs)` gives the action for one observation (or a row of
    actions for a batch), computed in mfea-rl's documented arithmetic (float32, each layer's
    sums in input order, the run's observation normaliser first), the same bits as `replay`."""

    def __init__(self, native: _native.Policy):
        self._native = native

    def __getattr__(self, name):
        # experiment, run, task, env, genome_id, observation, actions, action_rule
        return getattr(self._native, name)

    def outputs(self, observations) -> np.ndarray:
        """The network's outputs (float32) for one observation or a batch of them (rows)."""
        obs = np.ascontiguousarray(observations, dtype=np.float32)
        single = obs.ndim == 1
        result = self._native.outputs(obs.reshape(1, -1) if single else obs)
        return result[0] if single else result

    def __call__(self, observations):
        outputs = self.outputs(observations)
        if self.action_rule == "argmax":
            # Ties go to the lowest index, as in mfea-rl (numpy's argmax does the same).
            return np.argmax(outputs, axis=-1)
        return outputs

    def __repr__(self) -> str:
        return f"Policy({self.experiment} run {self.run}, task {self.task}, genome {self.genome_id})"


def policies(run_folder: PathLike) -> list[Policy]:
    """The policies of a run folder (its replayed `policies.json`, else its evolve log's final
    bests), of a `policies.json`, or of an evolve log."""
    return [Policy(p) for p in _native.load_policies(os.fspath(run_folder))]


def _warn_if_cut(path: PathLike, cut: str | None) -> None:
    if cut is not None:
        message = f"{os.fspath(path)}: read up to its last complete generation: {cut}"
        warnings.warn(message, PartialLogWarning, stacklevel=3)


def _topics(topics: Sequence[str] | None) -> list[str] | None:
    if topics is None:
        return None
    if isinstance(topics, str):
        return [topics]
    return [str(t) for t in topics]
