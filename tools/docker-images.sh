#!/usr/bin/env bash
# Build the covtrack images, covtrack-robot and covtrack-supervisor (Dockerfile targets), from
# wheels made here, so nothing inside the build needs the network.
#   tools/docker-images.sh                      BASE=covtrack-base:bookworm (tools/docker-base.sh)
#   BASE=python:3.11-slim tools/docker-images.sh   (a registry is reachable: no debootstrap)
# PY is the Python whose pip fetches the wheels (default .venv/bin/python, else python3). The
# dependency wheels are chosen for the image's Python (PYVER, 3.11) and glibc (GLIBC_MINOR: 2.36,
# Debian bookworm), not the host's, so any host with pip and access to PyPI (or its cache) works.
set -euo pipefail
cd "$(dirname "$0")/.."
BASE=${BASE:-covtrack-base:bookworm}
PYVER=${PYVER:-3.11}
GLIBC_MINOR=${GLIBC_MINOR:-36}
WHEELS=build/wheels
if [ -z "${PY:-}" ]; then
    if [ -x .venv/bin/python ]; then PY=.venv/bin/python; else PY=python3; fi
fi

if [ "$BASE" = covtrack-base:bookworm ]; then
    tools/docker-base.sh
fi
# Same sources, same wheel bytes (zip timestamps), so docker build's layer cache holds.
export SOURCE_DATE_EPOCH=${SOURCE_DATE_EPOCH:-315532800}
mkdir -p "$WHEELS"
rm -f "$WHEELS"/covtrack-*.whl  # the dependencies' wheels stay: pip download skips them
arch=$(uname -m)
# pip does not widen a manylinux_2_N platform to older glibc versions: name each one.
platforms=()
for minor in $(seq 17 "$GLIBC_MINOR"); do platforms+=(--platform "manylinux_2_${minor}_$arch"); done
echo "docker-images: wheels for CPython $PYVER, glibc <= 2.$GLIBC_MINOR ($arch) -> $WHEELS"
"$PY" -m pip wheel --quiet --no-deps -w "$WHEELS" .
wheel=$(ls "$WHEELS"/covtrack-*.whl)
"$PY" -m pip download --quiet --disable-pip-version-check -d "$WHEELS" --only-binary=:all: \
    --python-version "$PYVER" --implementation cp --abi "cp${PYVER/./}" \
    "${platforms[@]}" "$wheel[supervisor]"
# The dependencies are installed in a layer of their own, from these lists (pyproject.toml's),
# so a change to covtrack's code rebuilds only the last layer, not every dependency.
mkdir -p build/wheel-covtrack
rm -f build/wheel-covtrack/*.whl
mv "$wheel" build/wheel-covtrack/
"$PY" - "$WHEELS" <<'PYEOF'
import sys, tomllib
project = tomllib.load(open("pyproject.toml", "rb"))["project"]
base, extra = project["dependencies"], project["optional-dependencies"]["supervisor"]
for name, reqs in (("requirements-robot.txt", base), ("requirements-supervisor.txt", base + extra)):
    with open(f"{sys.argv[1]}/{name}", "w") as f:
        f.write("".join(f"{r}\n" for r in reqs))
PYEOF
for target in robot supervisor; do
    echo "docker-images: docker build --target $target --build-arg BASE=$BASE -t covtrack-$target"
    docker build --quiet --target "$target" --build-arg BASE="$BASE" -t "covtrack-$target" . \
        >/dev/null
done
docker image ls --format '{{.Repository}}:{{.Tag}} {{.Size}}' | grep -E '^covtrack-' | sort
