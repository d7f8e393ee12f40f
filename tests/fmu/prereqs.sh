#!/usr/bin/env bash
# System prerequisites of the FMU tests, installed when missing (Debian packages, as root):
# libclang for fmi-sys (a dev-dependency: bindgen reads the official FMI headers when the tests
# are built), python3-venv for the fmpy venv.
set -euo pipefail
need=()
if ! ls /usr/lib/llvm-*/lib/libclang.so* /usr/lib/x86_64-linux-gnu/libclang*.so* >/dev/null 2>&1; then
    need+=(libclang-dev)
fi
if ! python3 -c "import venv, ensurepip" >/dev/null 2>&1; then
    need+=(python3-venv)
fi
if [ ${#need[@]} -gt 0 ]; then
    echo "== installing ${need[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${need[@]}" >/dev/null
fi
