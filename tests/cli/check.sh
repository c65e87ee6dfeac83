# tests/cli/check.sh - the assertions of the shell CLI tests, sourced by each
# tests/cli/test_*.sh: check NAME CONDITION counts CONDITION (a command string,
# evaluated) as passed or failed and prints "FAIL: NAME" for a failure;
# check_summary prints the counts and returns non-zero when any check failed
# (the test's exit status, so CTest sees it).
pass=0; fail=0
check() { # name, condition (command string)
  if eval "$2"; then pass=$((pass+1)); else fail=$((fail+1)); echo "FAIL: $1"; fi
}
check_summary() {
  echo "$pass passed, $fail failed"
  [ "$fail" -eq 0 ]
}
