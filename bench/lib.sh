# Sourced by the bench scripts: the falltool binary, the Python of the reference sides, and
# smoke mode (tiny data, seconds; bench/smoke.sh runs every script that way, and .ci/run runs
# bench/smoke.sh so that no benchmark rots unnoticed).
#
#   FALLTOOL               the binary (default: CARGO_TARGET_DIR or target/, release build)
#   FALLTOOL_BENCH_PYTHON  the interpreter of the Python references (default: the venv
#                          .ci/setup makes, /var/tmp/venv-bench, else python3)
#   BENCH_SMOKE=1          smoke mode (also the scripts' --smoke flag)
#   BENCH_SKIPS            a file each skipped reference side is listed in (bench/smoke.sh)

bench_repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bench_bin=${FALLTOOL:-${CARGO_TARGET_DIR:-$bench_repo/target}/release/falltool}
if [ -z "${FALLTOOL_BENCH_PYTHON:-}" ]; then
  if [ -x /var/tmp/venv-bench/bin/python ]; then
    FALLTOOL_BENCH_PYTHON=/var/tmp/venv-bench/bin/python
  else
    FALLTOOL_BENCH_PYTHON=python3
  fi
fi
bench_smoke=${BENCH_SMOKE:-0}

# Takes --smoke off the front of the arguments: `bench_parse_smoke "$@"; set -- "${bench_args[@]}"`.
bench_parse_smoke() {
  bench_args=()
  for a in "$@"; do
    if [ "$a" = --smoke ]; then bench_smoke=1; else bench_args+=("$a"); fi
  done
}

# Whether the interpreter PYTHON imports every module named: `bench_has_python NAME PYTHON mod...`.
# Prints "skipped: NAME (...)" and records NAME in BENCH_SKIPS when not.
bench_has_python() {
  local name=$1 py=$2; shift 2
  if "$py" -c "import $(IFS=,; echo "$*")" 2>/dev/null; then
    return 0
  fi
  echo "skipped: $name ($py cannot import $*)"
  [ -n "${BENCH_SKIPS:-}" ] && echo "$name" >>"$BENCH_SKIPS"
  return 1
}

# BENCH_NO_FALLTOOL=1: a script that measures something else (bench/bag's harness).
if [ "${BENCH_NO_FALLTOOL:-0}" != 1 ] && [ ! -x "$bench_bin" ]; then
  echo "no falltool binary at $bench_bin (cargo build --release, or set FALLTOOL)" >&2
  exit 2
fi
