#!/usr/bin/env bash
# Every bad-input class of docs/bad-input.md, one case each (tests/data/bad/cases.txt):
# run the tool from tests/data/bad/ on the bad file, check the exit code and that
# stderr carries the exact line the table documents (FILE:LINE or the JSON key, and
# what was expected), and that docs/bad-input.md shows that same line.
# Usage: bad_input.sh BIN_DIR [--print]   (--print: show what each case gives, check nothing)
set -uo pipefail
bin=$(cd "$1" && pwd)
print=0
[[ ${2:-} == --print ]] && print=1
here=$(cd "$(dirname "$0")" && pwd)
source "$here/lib/common.bash"
data=$here/../data/bad
doc=$here/../../docs/bad-input.md
cd "$data" || exit 1

trim() { local s=$1; s=${s#"${s%%[![:space:]]*}"}; printf '%s' "${s%"${s##*[![:space:]]}"}"; }
cases=0
while IFS='|' read -r id rc cmd msg; do
  id=$(trim "$id")
  [[ -z $id || $id == \#* ]] && continue
  rc=$(trim "$rc") msg=$(trim "$msg") cmd=$(trim "${cmd//\{tmp\}/$tmp}")
  read -ra argv <<<"$cmd"
  timeout 20 "$bin/${argv[0]}" "${argv[@]:1}" </dev/null >"$tmp/out" 2>"$tmp/err"
  got=$?
  cases=$((cases + 1))
  if [[ $print -eq 1 ]]; then
    printf '%s | %s | %s | %s\n' "$id" "$got" "$cmd" "$(head -1 "$tmp/err")"
    continue
  fi
  check "$id: ${argv[0]} exits $rc" "$rc" "$got"
  if grep -qxF -- "$msg" "$tmp/err"; then
    echo "ok   $id: says the documented message"
  else
    echo "FAIL $id: expected the line: $msg"; echo "     got:"; sed 's/^/       /' "$tmp/err"
    fails=$((fails + 1))
  fi
  if ! grep -qF -- "$msg" "$doc"; then
    echo "FAIL $id: docs/bad-input.md does not show: $msg"
    fails=$((fails + 1))
  fi
done <"$data/cases.txt"

[[ $print -eq 1 ]] && exit 0
[[ $cases -ge 60 ]]
check "the table has every case ($cases)" 0 $?
[[ $fails -eq 0 ]] && echo "bad_input.sh: all $cases cases passed" || echo "bad_input.sh: $fails checks failed"
exit $(( fails > 0 ))
