#!/usr/bin/env bash
# What every tool has in common, as a newcomer meets it: `--version` says
# "TOOL VERSION", `--help` opens with "TOOL: what it does" and lists exit codes;
# the help's examples are ones that work (gimbal-sim's backgrounded --link example).
# Usage: tool_conventions.sh BIN_DIR
set -uo pipefail
bin=$1
source "$(dirname "$0")/lib/common.bash"

for tool in gimbal-ctl gimbal-sim imucal-fit imucal-synth imucal-encoder; do
  "$bin/$tool" --version >"$tmp/v" 2>&1
  check "$tool --version exits 0" 0 $?
  expect_text "$tool --version names the tool" "$tmp/v" "^$tool [0-9]+\.[0-9]+"
  "$bin/$tool" --help >"$tmp/h" 2>&1
  check "$tool --help exits 0" 0 $?
  expect_text "$tool --help opens with its name" <(head -1 "$tmp/h") "^$tool: "
  expect_text "$tool --help lists exit codes" "$tmp/h" "[Ee]xit codes"
done

# gimbal-sim's help shows no example that blocks (`$(gimbal-sim … | head -1)` waits
# for the simulator to exit); its --link example serves and is found by a client.
"$bin/gimbal-sim" --help >"$tmp/h" 2>&1
if grep -q 'head -1' "$tmp/h"; then echo "FAIL gimbal-sim --help still shows the blocking head -1 example"; fails=$((fails + 1)); else echo "ok   gimbal-sim --help has no blocking example"; fi
"$bin/gimbal-sim" --link "$tmp/gimbal0" --duration-s 5 -q >/dev/null 2>&1 &
sim=$!
for _ in $(seq 50); do [[ -e $tmp/gimbal0 ]] && break; sleep 0.1; done
"$bin/gimbal-ctl" -d "$tmp/gimbal0" status >"$tmp/status" 2>&1
check "gimbal-ctl status on the --link path of a backgrounded gimbal-sim" 0 $?
kill "$sim" 2>/dev/null; wait "$sim" 2>/dev/null

[[ $fails -eq 0 ]] || { echo "$fails failure(s)"; exit 1; }
echo "all tool-convention checks passed"
