#!/usr/bin/env bash
# Installs the acdep C/C++ library into PREFIX:
#   PREFIX/include/acdep.h, acdep.hpp         the generated C header and the C++ wrapper
#   PREFIX/lib/libacdep.so.VERSION, libacdep.a shared (SONAME libacdep.so.ABI, with the links
#                                             libacdep.so.ABI and libacdep.so) and static library
#   PREFIX/lib/pkgconfig/acdep.pc             pkg-config:  cc app.c $(pkg-config --cflags --libs acdep)
#   PREFIX/lib/cmake/acdep/acdepConfig*.cmake CMake:       find_package(acdep) -> acdep::acdep
# The pkg-config and CMake files locate the prefix relative to themselves, so an installed tree can
# be moved. Usage: scripts/install.sh PREFIX   (ACDEP_NO_BUILD=1 skips the cargo build).
set -euo pipefail
if [ $# -ne 1 ]; then
    echo "usage: $0 PREFIX" >&2
    exit 2
fi
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$1"
prefix=$(cd "$1" && pwd)
target=${CARGO_TARGET_DIR:-target}
case $target in /*) ;; *) target=$root/$target ;; esac

if [ -z "${ACDEP_NO_BUILD:-}" ]; then
    (cd "$root" && cargo build --release --lib)
fi
version=$(sed -n 's/^version = "\([^"]*\)"$/\1/p' "$root/Cargo.toml" | head -n 1)
if [ -z "$version" ]; then
    echo "install.sh: no version in Cargo.toml" >&2
    exit 1
fi

install -d "$prefix/include" "$prefix/lib/pkgconfig" "$prefix/lib/cmake/acdep"
install -m 644 "$root/include/acdep.h" "$root/include/acdep.hpp" "$prefix/include/"
# ABI version of the SONAME (build.rs): MAJOR, or 0.MINOR before 1.0.
case $version in
    0.*) abi=$(echo "$version" | cut -d. -f1-2) ;;
    *) abi=$(echo "$version" | cut -d. -f1) ;;
esac
install -m 755 "$target/release/libacdep.so" "$prefix/lib/libacdep.so.$version"
ln -sf "libacdep.so.$version" "$prefix/lib/libacdep.so.$abi"
ln -sf "libacdep.so.$abi" "$prefix/lib/libacdep.so"
install -m 644 "$target/release/libacdep.a" "$prefix/lib/"
for f in pkg/acdep.pc pkg/acdepConfig.cmake pkg/acdepConfigVersion.cmake; do
    case $f in
        *.pc) dest=$prefix/lib/pkgconfig/$(basename "$f") ;;
        *) dest=$prefix/lib/cmake/acdep/$(basename "$f") ;;
    esac
    sed -e "s|@VERSION@|$version|g" -e "s|@ABI@|$abi|g" "$root/scripts/$f.in" > "$dest"
done
echo "installed acdep $version into $prefix"
