#!/usr/bin/env bash
# samplerbench's test command (the README's second command; .ci/run calls exactly this).
# Installs what the tests need into ./.venv (idempotent), runs the test suite, then the small
# CI experiment and the convergence-rate regression check against the committed baseline.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
# shellcheck disable=SC1091
. "$VENV/bin/activate"
python -m pip install -q --upgrade pip
python -m pip install -q -e '.[test]'
# Headless Chromium for the report's browser test (Debian package; root on CI).
if ! command -v chromium >/dev/null 2>&1; then
  if [ "$(id -u)" = 0 ]; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) \
      || echo "warning: could not install chromium; the browser test will be skipped"
  else
    echo "warning: chromium missing and not root; the browser test will be skipped"
  fi
fi
# The viewer's browser tests must really run wherever Chromium is there or could be installed
# (root, as on CI): then a browser test that would skip fails instead (tests/conftest.py).
if [ "$(id -u)" = 0 ] || command -v chromium >/dev/null 2>&1; then
  export SAMPLERBENCH_REQUIRE_BROWSER=${SAMPLERBENCH_REQUIRE_BROWSER:-1}
fi
# Mitsuba, Dr.Jit and the LLVM library are dependencies: a mitsuba/drjit-marked test that
# would skip (LLVM discovery broken, say) fails instead (tests/conftest.py).
export SAMPLERBENCH_REQUIRE_MITSUBA=${SAMPLERBENCH_REQUIRE_MITSUBA:-1}
# lint and format first (pyproject.toml [tool.ruff]): seconds, and a failure names file:line
ruff check .
ruff format --check .
# -rs: every skip's reason goes into the log; -n auto: one pytest-xdist worker per core
# (most tests are single-threaded: numba compiles, numpy, the tracer at small sizes), each
# test file on one worker (--dist loadfile), so a file's module fixtures and the numba
# kernel variants its scenes need are built once
python -m pytest -q -rs -p no:cacheprovider -n auto --dist loadfile "$@"
samplerbench run configs/ci.yaml --out reports/ci/latest --overwrite
samplerbench check reports/ci/latest --baseline configs/baselines/ci.json
