#!/usr/bin/env bash
# The system packages the Rust tests need, installed with apt-get (through sudo when not root)
# where they are missing. scripts/test.sh sources this file before `cargo test`, so the PATH and
# STOPGO_REQUIRE_SLURM it exports reach the tests; run on its own, it only installs.
#
# - Headless Chromium (Debian's `chromium`, `fonts-dejavu-core`) for the viewer's end-to-end
#   test, crates/stopgo-cli/tests/browser.rs. STOPGO_SKIP_BROWSER_TESTS set (to anything, as the
#   test reads it): nothing installed, and the test skips itself where Chromium is missing.
#   STOPGO_CHROMIUM=PATH: that browser is used, nothing installed.
# - Slurm and munge (Debian's `slurm-wlm`, `munge`, without recommends) for the sweep's
#   array-job test, crates/stopgo-cli/tests/slurm.rs, which starts a single-node cluster of its
#   own and so runs only as root. As root, they are installed and STOPGO_REQUIRE_SLURM=1 is
#   exported (a Slurm that cannot run is then a failure, not a skip). Not root: nothing is
#   installed and the test skips itself with a note. STOPGO_SKIP_SLURM_TEST=1: nothing
#   installed, nothing required, the test skips itself.
set -euo pipefail

# The daemons (slurmctld, slurmd) live in sbin, which a user's PATH may lack.
case ":$PATH:" in *:/usr/sbin:*) ;; *) export PATH="$PATH:/usr/sbin:/sbin" ;; esac

stopgo_apt_install() {
  local sudo=""
  if [ "$(id -u)" -ne 0 ]; then
    if ! command -v sudo >/dev/null 2>&1; then
      echo "scripts/install-test-deps.sh: cannot install $* (not root, no sudo);" \
        "install them, or set STOPGO_SKIP_BROWSER_TESTS=1 / STOPGO_SKIP_SLURM_TEST=1" >&2
      return 1
    fi
    sudo="sudo"
  fi
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "scripts/install-test-deps.sh: cannot install $* (no apt-get: not Debian or Ubuntu);" \
      "install them, or set STOPGO_SKIP_BROWSER_TESTS=1 / STOPGO_SKIP_SLURM_TEST=1" >&2
    return 1
  fi
  local pkgs
  pkgs="$(printf '%s\n' "$@" | grep -v '^-' | tr '\n' ' ')"
  echo "installing ${pkgs% } (apt-get${sudo:+, through sudo})"
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get update -qq
  $sudo env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$@" >/dev/null
}

# Chromium where the browser test looks for it.
if [ -n "${STOPGO_SKIP_BROWSER_TESTS+set}" ]; then
  echo "browser tests: nothing installed (STOPGO_SKIP_BROWSER_TESTS is set)"
elif [ -n "${STOPGO_CHROMIUM:-}" ]; then
  "$STOPGO_CHROMIUM" --version
else
  if [ ! -x /usr/bin/chromium ] && [ ! -x /usr/bin/chromium-browser ]; then
    stopgo_apt_install chromium fonts-dejavu-core
  fi
  if [ -x /usr/bin/chromium ]; then
    /usr/bin/chromium --version
  elif [ -x /usr/bin/chromium-browser ]; then
    /usr/bin/chromium-browser --version
  else
    echo "scripts/install-test-deps.sh: no /usr/bin/chromium after apt-get install chromium" >&2
    exit 1
  fi
fi

if [ "${STOPGO_SKIP_SLURM_TEST:-}" = 1 ]; then
  echo "slurm test: skipped (STOPGO_SKIP_SLURM_TEST=1)"
elif [ "$(id -u)" -ne 0 ]; then
  echo "slurm test: will skip itself (it starts a cluster, so it runs only as root)"
else
  if ! command -v sbatch >/dev/null 2>&1 || ! command -v slurmctld >/dev/null 2>&1; then
    stopgo_apt_install --no-install-recommends slurm-wlm munge
  fi
  if ! command -v slurmd >/dev/null 2>&1; then
    echo "scripts/install-test-deps.sh: no slurmd after apt-get install slurm-wlm munge" >&2
    exit 1
  fi
  slurmd -V
  export STOPGO_REQUIRE_SLURM=1
fi
