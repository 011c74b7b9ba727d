#!/usr/bin/env bash
# The Python package's test suite (issue 46), as CI runs it: builds the extension once into a
# venv and runs python/tests/ with pytest. Run from anywhere; .ci/run calls it after `cargo test`.
#
# The extension is built with the workspace's `dev` profile, which Cargo.toml optimises
# (opt-level 3, as release), so it reuses the compiled dependencies of the crate's own builds in
# the same target directory. `pip install ./python` builds in release instead.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${REARRANGE_PY_VENV:-target/py-venv}
PYTHON=${PYTHON:-python3}
if [ ! -x "$VENV/bin/python" ]; then
  "$PYTHON" -m venv "$VENV"
fi
"$VENV/bin/pip" install --quiet --disable-pip-version-check \
  "maturin>=1.9,<2" "gymnasium>=1.0,<2" "numpy>=1.21" pytest
# REARRANGE_PY_INSTALL_ONLY=1: only prepare the venv (.ci/run does this while `cargo test`
# builds, so the downloads overlap the compile; the install above is then a quick no-op).
if [ -n "${REARRANGE_PY_INSTALL_ONLY:-}" ]; then
  exit 0
fi

start=$(date +%s)
rm -rf target/py-wheels
"$VENV/bin/maturin" build --quiet --profile dev -m python/Cargo.toml \
  --interpreter "$VENV/bin/python" --out target/py-wheels
"$VENV/bin/pip" install --quiet --disable-pip-version-check --force-reinstall --no-deps \
  target/py-wheels/rearrange-*.whl
echo "python/ci.sh: extension built and installed in $(( $(date +%s) - start )) s"

# pytest exits 5 when it collected no test: that is a failure here, never a pass.
set +e
"$VENV/bin/python" -m pytest -q -p no:cacheprovider python/tests "$@"
rc=$?
set -e
if [ "$rc" -eq 5 ]; then
  echo "python/ci.sh: pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
