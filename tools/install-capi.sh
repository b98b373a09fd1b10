#!/usr/bin/env bash
# Builds and installs libafc, the C library (crate afc-capi), the way cargo-c's
# `cargo cinstall` does, with or without cargo-c:
#
#   PREFIX/include/afc/afc.h, afc_features.h   the header, and the parts this build holds
#   PREFIX/lib/libafc.a                        static (debug info stripped)
#   PREFIX/lib/libafc.so.X.Y.Z, .so.SOVER, .so shared, SONAME libafc.so.SOVER (stripped)
#   PREFIX/lib/pkgconfig/afc.pc                pkg-config --cflags --libs afc
#   PREFIX/share/afc/cmake/afcConfig*.cmake    find_package(afc [COMPONENTS ...])
#
# SOVER is cargo-c's: 0.MINOR while the major version is 0 (every minor may break the ABI).
# With cargo-c on the PATH (`cargo cinstall`), it is used; without it, the same files are made
# here from cargo's own outputs (the same files, byte for byte but for the archive's member
# stamps): cargo-c 0.10.24 took 16 minutes to compile on a 2-core machine (2026-12-15), most
# of what the rest of CI takes, so CI takes this path.
#
# Usage: tools/install-capi.sh --prefix DIR [--features LIST] [--profile NAME] [--destdir DIR]
#                              [--with-cargo-c | --without-cargo-c]
set -euo pipefail

usage() {
    sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'
}

prefix="" features="" profile="capi" destdir="" cargo_c="auto"
while (($#)); do
    case "$1" in
        --prefix) prefix="${2:?--prefix needs a directory}"; shift 2 ;;
        --features) features="${2:?--features needs a list (scenario, emulator, wire, full)}"; shift 2 ;;
        --profile) profile="${2:?--profile needs a cargo profile}"; shift 2 ;;
        --destdir) destdir="${2:?--destdir needs a directory}"; shift 2 ;;
        --with-cargo-c) cargo_c="yes"; shift ;;
        --without-cargo-c) cargo_c="no"; shift ;;
        -h | --help) usage; exit 0 ;;
        *) echo "install-capi.sh: unknown argument '$1' (see --help)" >&2; exit 2 ;;
    esac
done
[[ -n "$prefix" ]] || { echo "install-capi.sh: --prefix DIR is required (see --help)" >&2; exit 2; }
[[ "$prefix" = /* ]] || prefix="$(pwd)/$prefix"
for tool in cargo python3 strip; do
    command -v "$tool" >/dev/null || { echo "install-capi.sh: '$tool' is needed and not on the PATH" >&2; exit 1; }
done
cd "$(dirname "$0")/.."

if [[ "$cargo_c" = auto ]]; then
    if cargo cinstall --version >/dev/null 2>&1; then cargo_c=yes; else cargo_c=no; fi
fi
root="${destdir}${prefix}"

if [[ "$cargo_c" = yes ]]; then
    # cargo-c reads [package.metadata.capi] of capi/Cargo.toml. --libdir lib: on Debian it
    # would otherwise pick lib/<multiarch>.
    args=(cinstall -p afc-capi --profile "$profile" --prefix "$prefix" --libdir "$prefix/lib")
    [[ -n "$features" ]] && args+=(--features "$features")
    [[ -n "$destdir" ]] && args+=(--destdir "$destdir")
    cargo "${args[@]}"
    # cargo cinstall copies the archive as built; the debug info of the standard library in it
    # is 60 % of its size.
    strip --strip-debug "$root/lib/libafc.a"
    strip --strip-unneeded "$root"/lib/libafc.so.*.*.*
    echo "install-capi.sh: installed libafc with cargo-c in $root"
    exit 0
fi

# Without cargo-c: one rustc invocation builds both library types; the SONAME goes to the
# linker as cargo-c passes it.
version=$(cargo pkgid -p afc-capi | sed 's/.*[#@]//')
IFS=. read -r major minor patch <<<"$version"
if ((major == 0 && minor == 0)); then sover="0.0.$patch"; elif ((major == 0)); then sover="0.$minor"; else sover="$major"; fi

messages=$(mktemp)
trap 'rm -f "$messages"' EXIT
build=(rustc -p afc-capi --profile "$profile" --lib --crate-type staticlib,cdylib --message-format json)
[[ -n "$features" ]] && build+=(--features "$features")
if ! cargo "${build[@]}" -- -C "link-arg=-Wl,-soname,libafc.so.$sover" --print native-static-libs >"$messages"; then
    python3 -c 'import json,sys
for line in open(sys.argv[1]):
    m = json.loads(line)
    if m.get("reason") == "compiler-message": print(m["message"]["rendered"], file=sys.stderr)' "$messages"
    echo "install-capi.sh: building afc-capi failed" >&2
    exit 1
fi
# The artefacts, the build script's OUT_DIR (afc_features.h, afcConfigVersion.cmake) and the
# system libraries a static link needs, from cargo's messages.
read -r staticlib cdylib out_dir native < <(python3 -c 'import json,sys
staticlib = cdylib = out_dir = None
native = ""
for line in open(sys.argv[1]):
    m = json.loads(line)
    if m.get("package_id", "").find("capi") < 0:
        continue
    if m["reason"] == "build-script-executed":
        out_dir = m["out_dir"]
    elif m["reason"] == "compiler-artifact" and "staticlib" in m["target"]["crate_types"]:
        for f in m["filenames"]:
            if f.endswith(".a"): staticlib = f
            if f.endswith(".so"): cdylib = f
    elif m["reason"] == "compiler-message":
        text = m["message"]["message"]
        if text.startswith("native-static-libs:"):
            native = text.split(":", 1)[1].strip()
print(staticlib, cdylib, out_dir, native.replace(" ", ","))' "$messages")
for f in "$staticlib" "$cdylib" "$out_dir/afc_features.h" "$out_dir/afcConfigVersion.cmake"; do
    [[ -e "$f" ]] || { echo "install-capi.sh: the build left no $f" >&2; exit 1; }
done

install -d "$root/include/afc" "$root/lib/pkgconfig" "$root/share/afc/cmake"
install -m 644 capi/include/afc.h "$out_dir/afc_features.h" "$root/include/afc/"
install -m 644 "$staticlib" "$root/lib/libafc.a"
strip --strip-debug "$root/lib/libafc.a"
install -m 755 "$cdylib" "$root/lib/libafc.so.$version"
strip --strip-unneeded "$root/lib/libafc.so.$version"
[[ "$sover" != "$version" ]] && ln -sf "libafc.so.$version" "$root/lib/libafc.so.$sover"
ln -sf "libafc.so.$version" "$root/lib/libafc.so"
install -m 644 capi/cmake/afcConfig.cmake "$out_dir/afcConfigVersion.cmake" "$root/share/afc/cmake/"
description=$(sed -n 's/^description = "\(.*\)"$/\1/p' capi/Cargo.toml)
cat >"$root/lib/pkgconfig/afc.pc" <<EOF
prefix=$prefix
exec_prefix=\${prefix}
libdir=\${prefix}/lib
includedir=\${prefix}/include

Name: afc
Description: $description
Version: $version
Libs: -L\${libdir} -lafc
Cflags: -I\${includedir}/afc
Libs.private: ${native//,/ }
EOF
echo "install-capi.sh: installed libafc $version (features: ${features:-none}) in $root"
