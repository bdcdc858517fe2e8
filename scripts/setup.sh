#!/usr/bin/env bash
# Installs the Debian 12 packages the cell needs, only those missing. Idempotent; run as root.
set -euo pipefail

packages=(
  build-essential cmake pkg-config git
  libopencv-dev libaravis-dev libusb-1.0-0-dev aravis-tools libmodbus-dev libgpiod-dev gpiod
  libyaml-cpp-dev libspdlog-dev libfmt-dev doctest-dev libcli11-dev nlohmann-json3-dev
  libsqlite3-dev sqlite3
  python3-pymodbus python3-serial-asyncio python3-opencv mbpoll
  opencv-doc
  clang libclang-rt-14-dev iproute2 util-linux
  libcpp-httplib-dev libssl-dev libmosquitto-dev mosquitto libsystemd-dev
  chromium dpkg-dev file
  systemd-container debootstrap
)
# node and npm: Debian's packages, unless the machine already has them (another node install
# provides both commands).
command -v npm >/dev/null && command -v node >/dev/null || packages+=(nodejs npm)

missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done

if ((${#missing[@]})); then
  if [ "$(id -u)" != 0 ]; then
    echo "setup: missing packages: ${missing[*]}; run as root to install them" >&2
    exit 1
  fi
  echo "setup: installing ${missing[*]}" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "${missing[@]}" >&2
fi

# The tests' independent Modbus peer: pymodbus.client imports serial_asyncio, which
# python3-pymodbus only recommends (and --no-install-recommends leaves out).
if ! /usr/bin/python3 -c 'import pymodbus.client' 2>/dev/null; then
  echo "setup: /usr/bin/python3 cannot import pymodbus.client; the Modbus tests need it" >&2
  exit 1
fi

# The HMI's browser test: playwright-core from npm, the version and checksum its committed lock file
# names, installed into tests/hmi/node_modules beside the test (where node looks for it), driving
# Debian's chromium. From npm's cache when it has it, else from the registry; no install scripts run
# and no browser is downloaded. Reinstalled when the lock file names another version.
root=$(cd "$(dirname "$0")/.." && pwd)
hmi_tests="$root/tests/hmi"
want=$(cd "$hmi_tests" && node -p 'require("./package-lock.json").packages["node_modules/playwright-core"].version')
have=$(cd "$hmi_tests" && node -p 'try { require("./node_modules/playwright-core/package.json").version } catch { "" }')
if [ "$have" != "$want" ]; then
  echo "setup: npm ci in tests/hmi (playwright-core $want)" >&2
  (cd "$hmi_tests" && PLAYWRIGHT_SKIP_BROWSER_DOWNLOAD=1 npm ci --prefer-offline --ignore-scripts --no-audit --no-fund >&2)
fi
