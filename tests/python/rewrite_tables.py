"""Rewrites a run folder's replay tables the way outside tools write them back, for the tests of
our readers (tests/replay_cli.rs):

    rewrite_tables.py RUN_FOLDER MODE

MODE `pandas`: read and written by pandas with its defaults (categoricals as plain strings,
genome ids as int64, nullable integers as floats, snappy); `large`: pyarrow with large strings,
int64 ids and gzip; `lz4`: pyarrow with dictionaries of int8 keys over large strings, and lz4.
"""

import sys

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq


def main():
    run, mode = sys.argv[1], sys.argv[2]
    for name in ["episodes.parquet", "trajectories.parquet"]:
        path = f"{run}/{name}"
        if mode == "pandas":
            frame = pd.read_parquet(path)
            for column in frame.columns:
                if isinstance(frame[column].dtype, pd.CategoricalDtype):
                    frame[column] = frame[column].astype(str)
            frame["genome_id"] = frame["genome_id"].astype("int64")
            frame.to_parquet(path, index=False)
            continue
        table = pq.read_table(path)
        columns = []
        for field, column in zip(table.schema, table.columns):
            if pa.types.is_dictionary(field.type):
                wanted = pa.large_string() if mode == "large" else pa.dictionary(pa.int8(), pa.large_string())
                column = column.cast(pa.large_string()).cast(wanted) if mode != "large" else column.cast(wanted)
            elif field.name in ("genome_id", "episode", "run"):
                column = column.cast(pa.int64())
            columns.append(column)
        rewritten = pa.table(columns, names=table.column_names)
        pq.write_table(rewritten, path, compression="gzip" if mode == "large" else "lz4")


if __name__ == "__main__":
    main()
