#!/bin/sh
# check_readme_config.sh TCLF_CONFIG_DOC README: the README's configuration reference (between the
# config-table markers) must be, line for line, what tclf-config-doc --markdown generates from the
# schema table that the parser and validate_config check against.
set -eu
doc=$1
readme=$2
generated=$(mktemp)
committed=$(mktemp)
trap 'rm -f "$generated" "$committed"' EXIT
"$doc" --markdown >"$generated"
[ -s "$generated" ] || { echo "tclf-config-doc --markdown printed nothing" >&2; exit 1; }
sed -n '/^<!-- config-table: begin/,/^<!-- config-table: end/p' "$readme" | sed '1d;$d' >"$committed"
if ! diff -u "$committed" "$generated" >&2; then
  echo "README.md's configuration table is stale (- README, + schema); regenerate the lines" \
       "between the config-table markers with: tclf-config-doc --markdown" >&2
  exit 1
fi
echo "README configuration table matches the schema ($(wc -l <"$generated") lines)"
