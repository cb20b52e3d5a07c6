#!/usr/bin/env bash
# run.sh NP PROGRAM [ARGS...]: PROGRAM on NP MPI ranks (more ranks than cores allowed; as root
# too, where CI runs as root).
set -euo pipefail
np=$1
shift
flags=(--oversubscribe)
[ "$(id -u)" = 0 ] && flags+=(--allow-run-as-root)
exec mpirun "${flags[@]}" -np "$np" "$@"
