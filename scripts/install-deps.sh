#!/usr/bin/env bash
# Installs the Debian 12 packages hardline builds and tests with, only those missing.
# Used by the README's commands, CI (.ci/run) and docker/. Needs root or sudo.
# --test also installs what only the tests need (scripts/test.sh): Debian's chromium for the
# browser viewer's end-to-end test, and node + npm where there is no node yet.
# --fuzz also installs what the libFuzzer build needs (scripts/fuzz.sh): clang 14 and its
# compiler-rt (libFuzzer, ASan and UBSan runtimes). Flags combine.
set -euo pipefail

PACKAGES=(
  build-essential cmake ninja-build pkg-config ccache
  libembree-dev libopenvdb-dev libnanovdb-dev libboost-iostreams-dev libopenmesh-dev
  libopenimageio-dev libopencolorio-dev libtinygltf-dev libglm-dev libtbb-dev libboost-dev
  libturbojpeg0-dev zlib1g-dev nlohmann-json3-dev libgtest-dev libgmock-dev libbenchmark-dev
  # CLI11: the command-line parser of every program (cli/).
  libcli11-dev
  # stb_image's header: a glTF image's size is read before tinygltf decodes it.
  libstb-dev
  # OpenImageIO's CMake targets name /usr/bin/iconvert & co., which only this package has:
  # without it find_package(OpenImageIO) fails on a fresh machine.
  openimageio-tools
)

for arg in "$@"; do
  case "$arg" in
    --test)
      PACKAGES+=(chromium)
      # The reverse-proxy test (tests/proxy): docker/nginx/hardline.conf run by nginx over TLS.
      PACKAGES+=(nginx-light openssl curl python3)
      command -v node >/dev/null 2>&1 || PACKAGES+=(nodejs)
      command -v npm >/dev/null 2>&1 || PACKAGES+=(npm)
      ;;
    --fuzz)
      PACKAGES+=(clang-14 libclang-rt-14-dev)
      ;;
  esac
done

missing=()
for p in "${PACKAGES[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#PACKAGES[@]} packages present"
  exit 0
fi

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
echo "install-deps: installing ${missing[*]}"
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get update -qq
$SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}"
