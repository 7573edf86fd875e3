#!/bin/sh
# Regenerate the LIGGGHTS fixture of tests/test_liggghts.py with Debian's LIGGGHTS 3.8
# (apt-get install liggghts): writes atoms.dump, pairs.dump and log.liggghts into DIR
# (default: this directory). About 3 s on one core.
set -e
here=$(cd "$(dirname "$0")" && pwd)
dir=${1:-$here}
mkdir -p "$dir"
cd "$dir"
liggghts -in "$here/in.box" -var dir "$dir" -log "$dir/log.liggghts" > /dev/null
