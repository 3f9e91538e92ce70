"""Runs one of the queries here on a pipeline's output folder with Python's duckdb, no DuckDB
command-line tool needed:

    python3 analysis/duckdb/run.py analysis/duckdb/test_returns.sql out/quickstart

`{root}` in the query stands for the folder. With the duckdb command-line tool instead:
    duckdb -c "$(sed 's#{root}#out/quickstart#g' analysis/duckdb/test_returns.sql)"
"""

import sys

import duckdb


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: python3 analysis/duckdb/run.py QUERY.sql OUTPUT_FOLDER")
    query, root = sys.argv[1], sys.argv[2]
    with open(query) as f:
        sql = f.read().replace("{root}", root)
    duckdb.sql(sql).show(max_rows=10_000, max_width=200)


if __name__ == "__main__":
    main()
