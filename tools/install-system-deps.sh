#!/usr/bin/env bash
# Install the Debian packages robodance's tests need, only those missing.
#   EGL/Mesa: headless MuJoCo rendering (libopengl0 is needed by PyOpenGL, not only libegl1).
#   gcc-avr, avr-libc, binutils-avr: the ATmega328P firmware.  simavr, libsimavr-dev, libelf-dev:
#   the firmware end-to-end test.  clang, libclang-rt-14-dev: the libFuzzer harness.
#   avrdude: flashing a real board (`make -C firmware flash`).
#   xvfb, xauth: a virtual display for the `play --sim` viewer smoke test (skipped without it).
#   chromium: the studio's end-to-end tests (Playwright drives it headless at /usr/bin/chromium).
set -euo pipefail
PKGS=(libegl1 libgl1-mesa-dri libopengl0
      gcc-avr avr-libc binutils-avr simavr libsimavr-dev libelf-dev
      clang libclang-rt-14-dev avrdude
      xvfb xauth
      chromium)
missing=()
for p in "${PKGS[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then
  echo "system packages: all present"
  exit 0
fi
echo "system packages: installing ${missing[*]}"
SUDO=""
if [ "$(id -u)" -ne 0 ]; then
  if command -v sudo >/dev/null; then SUDO="sudo"; else
    echo "robodance: error: need root (or sudo) to apt-get install ${missing[*]}" >&2; exit 2; fi
fi
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
