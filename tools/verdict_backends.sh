#!/usr/bin/env bash
# The verdict-bearing tests under two numerical back-ends other than the CI machine's own (issue 21):
#   avx2        - OpenBLAS Haswell kernels, numpy without its AVX-512 dispatch, numba compiled for haswell:
#                 what an AVX2-only CPU (e.g. AMD EPYC) runs;
#   sandybridge - OpenBLAS Sandybridge kernels, numpy without AVX2/AVX-512 paths, numba for sandybridge.
# Each back-end gets empty numba and kernel caches, so no code compiled for this CPU is reused.
# Usage (from the repository root, in its venv): tools/verdict_backends.sh [pytest args...]
set -u
cd "$(dirname "$0")/.."
args=("$@")
# default: the modules whose outcome is a verdict, and the certify CLI tests outside them
[ ${#args[@]} -gt 0 ] || args=(tests/ni tests/loop tests/fit tests/family -q
                              tests/test_cli_issue14.py::test_json_dash_prints_json_on_stdout
                              tests/test_cli_issue14.py::test_certify_details_have_no_numpy_array_repr)
rc=0
for backend in avx2 sandybridge; do
  case $backend in
    avx2) settings=(OPENBLAS_CORETYPE=Haswell NUMBA_CPU_NAME=haswell
                    "NPY_DISABLE_CPU_FEATURES=X86_V4 AVX512_ICL AVX512_SPR") ;;
    sandybridge) settings=(OPENBLAS_CORETYPE=Sandybridge NUMBA_CPU_NAME=sandybridge
                           "NPY_DISABLE_CPU_FEATURES=X86_V4 AVX512_ICL AVX512_SPR X86_V3") ;;
  esac
  caches=$(mktemp -d)
  echo "== back-end $backend: ${settings[*]}"
  start=$SECONDS
  env "${settings[@]}" NUMBA_CACHE_DIR="$caches/numba" HIGS_KERNEL_CACHE="$caches/kernels" \
    python -m pytest -p no:cacheprovider "${args[@]}" || rc=1
  echo "== back-end $backend: $((SECONDS - start)) s"
  rm -rf "$caches"
done
exit $rc
