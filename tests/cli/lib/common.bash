# Shared by the tests/cli/*.sh scripts (sourced, not run): a scratch folder that
# is removed on exit, and the check helpers that count failures in $fails.
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fails=0
check() {  # check NAME EXPECTED_RC ACTUAL_RC
  if [[ $2 -ne $3 ]]; then echo "FAIL $1: exit $3, expected $2"; fails=$((fails + 1)); else echo "ok   $1"; fi
}
expect_text() {  # expect_text NAME FILE PATTERN
  if grep -qE -- "$3" "$2"; then echo "ok   $1"; else echo "FAIL $1: no '$3' in:"; cat "$2"; fails=$((fails + 1)); fi
}
