#!/usr/bin/env bash
# The Python package (python/): built and installed by pip into a fresh virtual environment, as a
# user installs it, then its tests (python/tests/) run with pytest against the command line built
# beside it. .ci/run calls it after `cargo test --workspace`, whose builds it shares.
set -euo pipefail
cd "$(dirname "$0")/.."

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# Debian's own python3 keeps venv in a package of its own.
python3 -m venv "$work/venv" 2> /dev/null || {
    apt-get install -y -qq --no-install-recommends python3-venv > /dev/null
    python3 -m venv "$work/venv"
}
py="$work/venv/bin/python"

# The extension is built with the dev profile into the repository's target/ (python/.cargo/config.toml
# names it): its dependencies are then the ones `cargo test` built, where a release build would
# compile every one again. Give KOPARKA_PYTHON_PROFILE=release to build as `pip install ./python` does.
export MATURIN_PEP517_ARGS="--profile ${KOPARKA_PYTHON_PROFILE:-dev}"
"$py" -m pip install --quiet --disable-pip-version-check ./python pytest numpy pandas dask distributed matplotlib mypy

# The stubs say what the extension has (stubtest imports it), and the package and the examples
# type-check against them.
"$py" -m mypy.stubtest koparka._koparka
"$py" -m mypy --ignore-missing-imports python/koparka examples/dask_sweep.py examples/impact_study.py

# The command line whose answers the tests hold the package to.
if [ -z "${KOPARKA_BIN:-}" ]; then
    [ -x target/debug/koparka ] || cargo build --quiet --bin koparka
    export KOPARKA_BIN="$PWD/target/debug/koparka"
fi
# lavapipe wants a private runtime folder, or it warns on every device.
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
chmod 700 "$XDG_RUNTIME_DIR"

status=0
"$py" -m pytest python/tests -q -p no:cacheprovider "$@" || status=$?
# pytest's 5 is "no tests were collected": a failure here, never a pass.
if [ "$status" -eq 5 ]; then
    echo "error: pytest collected no test in python/tests" >&2
    exit 1
fi
exit "$status"
