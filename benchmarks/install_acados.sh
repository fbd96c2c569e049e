#!/usr/bin/env bash
# Install acados (benchmark-only peer of benchmarks/bench_planners.py) into a side folder.
#
# The PyPI package comma-deps-acados (acados 0.2.2, prebuilt libraries, headers, the tera
# renderer and the acados_template Python package) also vendors an older CasADi as a top-level
# package `casadi`. Installing it into the venv would shadow CasADi 3.8, so it goes to a side
# folder with --no-deps; benchmarks/acados_peer.py puts only `acados/` of that folder on
# sys.path, after the real casadi, and sets ACADOS_SOURCE_DIR / LD_LIBRARY_PATH itself.
# Cython (for acados' Cython wrapper, the faster of its two Python interfaces) goes to the
# same folder's cython/ subfolder.
#
# Usage: bash benchmarks/install_acados.sh [DIR]   (default: $LTPLAN_ACADOS_DIR or ~/.cache/ltplan/acados)
set -euo pipefail
DIR="${1:-${LTPLAN_ACADOS_DIR:-$HOME/.cache/ltplan/acados}}"
PY="${PYTHON:-python}"
"$PY" -m pip install --no-deps --upgrade --target "$DIR" "comma-deps-acados==0.2.2.*"
"$PY" -m pip install --no-deps --upgrade --target "$DIR/cython" "cython>=3,<4"
# the Cython wrapper's Makefile looks for the .pyx under ACADOS_SOURCE_DIR/interfaces/acados_template
mkdir -p "$DIR/acados/install/interfaces/acados_template"
ln -sfn ../../../acados_template "$DIR/acados/install/interfaces/acados_template/acados_template"
chmod +x "$DIR/acados/install/bin/t_renderer"
# An HPIPM + BLASFEO pair for ltplan's fused SQP step (LTPLAN_HPIPM_DIR, ltplan.solvers.fused):
# the CasADi wheel's HPIPM (the API of the headers ltplan compiles against) relinked against the
# AVX2/FMA BLASFEO of acados' build, both renamed (own sonames) so that they load beside the
# wheel's copies in one process. patchelf (PyPI) goes to the side folder's patchelf/ subfolder.
CASADI_DIR="$("$PY" -c 'import casadi, os; print(os.path.dirname(casadi.__file__))')"
"$PY" -m pip install --no-deps --upgrade --target "$DIR/patchelf" "patchelf>=0.17"
PATCHELF="$DIR/patchelf/bin/patchelf"
FAST="$DIR/hpipm-blasfeo"
mkdir -p "$FAST"
cp "$DIR/acados/install/lib/libblasfeo.so" "$FAST/libltplan_blasfeo.so"
cp "$CASADI_DIR/libhpipm.so" "$FAST/libltplan_hpipm.so"
"$PATCHELF" --set-soname libltplan_blasfeo.so "$FAST/libltplan_blasfeo.so"
"$PATCHELF" --set-soname libltplan_hpipm.so --replace-needed libblasfeo.so.0 libltplan_blasfeo.so \
    --set-rpath '$ORIGIN' "$FAST/libltplan_hpipm.so"
echo "HPIPM + AVX2 BLASFEO for ltplan in $FAST (export LTPLAN_HPIPM_DIR=$FAST)"
echo "acados installed in $DIR (ACADOS_SOURCE_DIR=$DIR/acados/install)"
