"""Runs every shipped example of analysis/ (DuckDB SQL files and Python scripts) on a pipeline's
output folder, printing each one's result under a `== name` heading.

    python tests/python/run_examples.py ANALYSIS_DIR OUTPUT_DIR
"""

import pathlib
import subprocess
import sys

import duckdb

analysis, root = pathlib.Path(sys.argv[1]), sys.argv[2]
for sql in sorted((analysis / "duckdb").glob("*.sql")):
    print(f"== {sql.name}")
    result = duckdb.connect().execute(sql.read_text().replace("{root}", root))
    for row in result.fetchall():
        print(row)
for script in sorted(analysis.glob("*_pandas.py")):
    print(f"== {script.name}")
    print(subprocess.run([sys.executable, str(script), root], check=True, capture_output=True, text=True).stdout)
