# Sourced by test.sh and .ci/run: installs Debian packages that are missing.
#
#   ensure_packages WHY PKG...   installs those of PKG that dpkg does not have, as root or
#                                through sudo; fails naming them (and WHY) when it cannot.

ensure_packages() {
    local why=$1
    shift
    local missing=() pkg
    for pkg in "$@"; do
        # Installed, not merely known: a removed package keeps its configuration files, and
        # `dpkg -s` still succeeds for it.
        [ "$(dpkg-query -W -f='${db:Status-Status}' "$pkg" 2>/dev/null)" = installed ] || missing+=("$pkg")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    local as_root=()
    if [ "$(id -u)" -ne 0 ]; then
        if command -v sudo >/dev/null 2>&1; then
            as_root=(sudo)
        else
            echo "${0##*/}: $why needs the Debian packages ${missing[*]}; install them as root (apt-get install ${missing[*]}) and run again" >&2
            return 1
        fi
    fi
    echo "${0##*/}: installing ${missing[*]} ($why)"
    "${as_root[@]}" apt-get update -qq &&
        DEBIAN_FRONTEND=noninteractive "${as_root[@]}" apt-get install -y -qq "${missing[@]}"
}

# What `cargo test --workspace --release` needs beyond the Rust toolchain: the figures
# (plotters) render text through fontconfig and FreeType with the DejaVu fonts; the C examples
# and the drive bridge need a C compiler; the installed C library's test builds the C++
# example with CMake and reads the libraries with binutils (nm, readelf) and pkg-config; the
# dashboard's end-to-end test runs it in a terminal (tmux).
TEST_PACKAGES=(libfontconfig1-dev libfreetype-dev fonts-dejavu-core pkg-config gcc g++ cmake binutils tmux)
