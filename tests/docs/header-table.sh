#!/usr/bin/env bash
# Checks the header table of docs/CONCEPTS.md against the headers: every row that names one
# header (`name.hpp`) must list, in its third column, exactly the maskrl headers that file
# includes itself ("none" for none; underscores written as spaces, ".hpp" left off; text in
# parentheses is a comment). Rows that name several headers (a glob) are not checked. Every
# header but maskrl.hpp and those of envs/nav/ must have a row.
# Usage: header-table.sh SOURCE_DIR
set -euo pipefail
root=${1:?usage: header-table.sh SOURCE_DIR}
doc="$root/docs/CONCEPTS.md"
[[ -f "$doc" ]] || { echo "header-table: $doc is missing" >&2; exit 1; }

failures=0 rows=0
while IFS= read -r line; do
    header=$(sed -E 's/^\| `([a-z0-9_/]+\.hpp)` \|.*/\1/' <<<"$line")
    listed=$(awk -F'|' '{print $4}' <<<"$line" | sed -E 's/\([^)]*\)//g' | tr ',' '\n' |
        sed -E 's/^ +//; s/ +$//' | grep -v -x -e '' -e none | sort -u || true)
    file="$root/include/maskrl/$header"
    rows=$((rows + 1))
    if [[ ! -f "$file" ]]; then
        echo "docs/CONCEPTS.md: the header table names $header, which include/maskrl does not have" >&2
        failures=$((failures + 1))
        continue
    fi
    actual=$(grep -o -E '^#include "maskrl/[a-z0-9_/]+\.hpp"' "$file" |
        sed -E 's/^#include "maskrl\/(.*)\.hpp"/\1/; s/_/ /g' | sort -u || true)
    if [[ "$listed" != "$actual" ]]; then
        echo "docs/CONCEPTS.md: the row of $header lists its includes as:" >&2
        echo "    ${listed//$'\n'/, }" >&2
        echo "  but include/maskrl/$header includes:" >&2
        echo "    ${actual//$'\n'/, }" >&2
        failures=$((failures + 1))
    fi
done < <(grep -E '^\| `[a-z0-9_/]+\.hpp` \|' "$doc")

# every header has a row, but the umbrella maskrl.hpp and the robot's envs/nav/ (one row)
while IFS= read -r header; do
    if ! grep -q -F "| \`$header\` |" "$doc"; then
        echo "docs/CONCEPTS.md: include/maskrl/$header has no row in the header table" >&2
        failures=$((failures + 1))
    fi
done < <(cd "$root/include/maskrl" && find . -name '*.hpp' -not -path './envs/nav/*' \
    -not -name maskrl.hpp | sed 's|^\./||' | sort)

if ((rows < 20)); then
    echo "docs/CONCEPTS.md: only $rows header rows found; has the table's layout changed?" >&2
    exit 1
fi
if ((failures > 0)); then
    echo "header-table: $failures of $rows rows disagree with the headers" >&2
    exit 1
fi
echo "header-table: all $rows header rows agree with the headers' includes"
