#!/usr/bin/env bash
# scripts/setup against stand-ins for the package tools: a fake dpkg-query that reports the
# packages named in FAKE_MISSING as not installed (and FAKE_UNKNOWN as never heard of, as dpkg
# does for a name it has no record of), a fake apt-get that records its arguments (and fails
# where FAKE_APT_FAIL says), and fake id / sudo for "not root, with or without sudo".
# Usage: setup_test.sh [SETUP]   (default: scripts/setup of this checkout)
set -uo pipefail

here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
setup=${1:-$here/../../scripts/setup}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fake=$work/bin
mkdir -p "$fake"

cat >"$fake/dpkg-query" <<'STANDIN'
#!/usr/bin/env bash
# dpkg-query -W -f=FORMAT PKG...: prints FORMAT for each known package; exits 1 if any is not installed
fmt='${Package}\t${Status}\n'
pkgs=()
for a in "$@"; do
  case "$a" in
    -W) ;;
    -f=*) fmt=${a#-f=} ;;
    --showformat=*) fmt=${a#--showformat=} ;;
    *) pkgs+=("$a") ;;
  esac
done
rc=0
for p in "${pkgs[@]}"; do
  if [[ " ${FAKE_UNKNOWN:-} " == *" $p "* ]]; then
    echo "dpkg-query: no packages found matching $p" >&2
    rc=1
    continue
  fi
  state=installed
  if [[ " ${FAKE_MISSING:-} " == *" $p "* ]]; then state=not-installed; rc=1; fi
  line=${fmt//'${Package}'/$p}
  line=${line//'${db:Status-Status}'/$state}
  printf '%b' "$line"
done
exit $rc
STANDIN

cat >"$fake/apt-get" <<'STANDIN'
#!/usr/bin/env bash
echo "$*" >>"$FAKE_LOG"
case "${FAKE_APT_FAIL:-}" in
  "$1")
    echo "E: Unable to locate package no-such-package" >&2
    exit 100 ;;
esac
echo "fake apt-get: $1 ok"
STANDIN

cat >"$fake/id" <<'STANDIN'
#!/usr/bin/env bash
[ "${1:-}" = -u ] && { echo "${FAKE_UID:-0}"; exit 0; }
exec /usr/bin/id "$@"
STANDIN

cat >"$fake/sudo" <<'STANDIN'
#!/usr/bin/env bash
[ "${FAKE_SUDO:-none}" = ok ] || { echo "sudo: a password is required" >&2; exit 1; }
[ "${1:-}" = -n ] && shift
echo "sudo $*" >>"$FAKE_LOG"
exec "$@"
STANDIN
chmod +x "$fake"/*

failures=0
passes=0
check() {  # check DESCRIPTION CONDITION...
  local what=$1
  shift
  if "$@"; then
    passes=$((passes + 1))
  else
    failures=$((failures + 1))
    echo "FAIL [$case_name]: $what" >&2
    echo "  exit: $rc" >&2
    sed 's/^/  stderr| /' "$work/err" >&2
    [ -f "$FAKE_LOG" ] && sed 's/^/  apt log| /' "$FAKE_LOG" >&2
  fi
}

run_setup() {  # run_setup NAME [VAR=VALUE...]: runs setup with the stand-ins first on PATH
  case_name=$1
  shift
  export FAKE_LOG=$work/$case_name.apt.log
  rm -f "$FAKE_LOG"
  local start end
  start=$(date +%s%N)
  env PATH="$fake:$PATH" FAKE_MISSING= FAKE_UNKNOWN= FAKE_APT_FAIL= FAKE_UID=0 FAKE_SUDO=none "$@" \
    bash "$setup" ${setup_args:-} >"$work/out" 2>"$work/err" </dev/null
  rc=$?
  end=$(date +%s%N)
  elapsed_ms=$(((end - start) / 1000000))
}
apt_log() { [ -f "$FAKE_LOG" ] && cat "$FAKE_LOG"; }
err_has() { grep -qF -- "$1" "$work/err"; }

# 1. nothing missing: no apt call, exit 0, well under a second, quiet
run_setup nothing_missing
check "exit 0" test "$rc" -eq 0
check "apt-get not called" test ! -e "$FAKE_LOG"
check "under a second (took ${elapsed_ms} ms)" test "$elapsed_ms" -lt 1000
check "prints nothing" test ! -s "$work/err"

# 2. some missing: apt-get update once, then install exactly the missing ones
run_setup some_missing FAKE_MISSING="libbullet-dev ccache python3-numpy"
check "exit 0" test "$rc" -eq 0
check "apt-get update once, then install of exactly the missing ones (in list order)" \
  test "$(apt_log)" = "update -q
install -y -q --no-install-recommends ccache libbullet-dev python3-numpy"
# the list's length, from the script itself (it grows)
listed=$(sed -n '/^packages=(/,/^)/p' "$setup" | grep -v '[()]' | wc -w)
check "names the missing packages" err_has "3 of $listed Debian packages are missing: ccache libbullet-dev python3-numpy"
check "says what it did" err_has "installed 3 packages"

# 3. a package dpkg has never heard of counts as missing too
run_setup unknown_package FAKE_UNKNOWN="libcli11-dev" FAKE_MISSING="openssl"
check "exit 0" test "$rc" -eq 0
check "installs the unknown and the not-installed one" \
  test "$(apt_log | tail -n 1)" = "install -y -q --no-install-recommends libcli11-dev openssl"

# 4. apt-get install fails (a package that does not exist): apt's message, the command, non-zero
run_setup install_fails FAKE_MISSING="ccache" FAKE_APT_FAIL=install
check "non-zero exit" test "$rc" -ne 0
check "shows apt's message" err_has "E: Unable to locate package no-such-package"
check "says which step failed" err_has "apt-get install failed (exit 100)"
check "prints the command to run" err_has "apt-get install -y --no-install-recommends ccache"

# 5. apt-get update fails: no install attempted
run_setup update_fails FAKE_MISSING="ccache" FAKE_APT_FAIL=update
check "non-zero exit" test "$rc" -ne 0
check "says which step failed" err_has "apt-get update failed (exit 100)"
check "no install after a failed update" test "$(apt_log)" = "update -q"

# 6. not root, no password-less sudo: nothing run, the exact command printed
run_setup no_root_no_sudo FAKE_MISSING="ccache libeigen3-dev" FAKE_UID=1000 FAKE_SUDO=none
check "non-zero exit" test "$rc" -ne 0
check "apt-get not called" test ! -e "$FAKE_LOG"
check "says why" err_has "not root and has no password-less sudo"
check "prints the exact command" \
  err_has "apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ccache libeigen3-dev"

# 7. not root, password-less sudo: installs through sudo
run_setup sudo FAKE_MISSING="ccache" FAKE_UID=1000 FAKE_SUDO=ok
check "exit 0" test "$rc" -eq 0
check "apt-get run through sudo" \
  test "$(apt_log | grep -c '^sudo apt-get')" -eq 2

# 8a. the tests' packages only with --test (what scripts/dev test runs): a missing browser is
# installed then, and left alone otherwise
run_setup test_packages_not_asked FAKE_MISSING="chromium"
check "exit 0" test "$rc" -eq 0
check "no install without --test" test ! -e "$FAKE_LOG"
setup_args=--test run_setup test_packages FAKE_MISSING="chromium ccache"
check "exit 0" test "$rc" -eq 0
check "--test installs the build's and the tests' missing packages" \
  test "$(apt_log | tail -n 1)" = "install -y -q --no-install-recommends ccache chromium"
setup_args=--bogus run_setup bad_argument
check "an unknown argument: exit 2" test "$rc" -eq 2
check "... naming it" err_has "unknown argument --bogus"

# 8. no dpkg-query at all (not Debian): says so, lists the packages, non-zero
mkdir -p "$work/bare"
for tool in bash env id; do ln -sf "$(command -v "$tool")" "$work/bare/$tool"; done
case_name=no_dpkg
FAKE_LOG=$work/no_dpkg.apt.log
env PATH="$work/bare" /bin/bash "$setup" >"$work/out" 2>"$work/err" </dev/null
rc=$?
check "non-zero exit" test "$rc" -ne 0
check "says it needs Debian" err_has "dpkg-query not found"

# 9. scripts/dev names each phase, and the phase it failed in
dev=${setup%/setup}/dev
mkdir -p "$work/root/scripts"
cp "$dev" "$work/root/scripts/dev"
printf '#!/bin/sh\necho "fake setup: broken" >&2\nexit 3\n' >"$work/root/scripts/setup"
chmod +x "$work/root/scripts/setup"
case_name=dev_setup_fails
bash "$work/root/scripts/dev" build >"$work/out" 2>"$work/err" </dev/null
rc=$?
check "non-zero exit" test "$rc" -ne 0
check "announces the set-up phase" err_has "scripts/dev build: set-up"
check "names the phase it failed in" err_has 'scripts/dev build: FAILED in phase "set-up'
printf '#!/bin/sh\nexit 0\n' >"$work/root/scripts/setup"
printf '#!/bin/sh\necho "fake cmake: no" >&2\nexit 1\n' >"$fake/cmake"
chmod +x "$fake/cmake"
case_name=dev_configure_fails
PATH="$fake:$PATH" bash "$work/root/scripts/dev" test >"$work/out" 2>"$work/err" </dev/null
rc=$?
check "non-zero exit" test "$rc" -ne 0
check "names the phase it failed in" err_has 'scripts/dev test: FAILED in phase "configure'

echo "setup_test: $passes passed, $failures failed"
[ "$failures" -eq 0 ]
