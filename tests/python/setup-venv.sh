#!/usr/bin/env bash
# Creates (once) the venv of outside tools the tests use: tests/python/setup-venv.sh DIR
set -euo pipefail
venv=${1:?usage: setup-venv.sh DIR}
here=$(cd "$(dirname "$0")" && pwd)
stamp="$venv/.requirements"
if [ -x "$venv/bin/python" ] && cmp -s "$here/requirements.txt" "$stamp"; then
    exit 0
fi
rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/pip" install --quiet --disable-pip-version-check -r "$here/requirements.txt"
cp "$here/requirements.txt" "$stamp"
