#!/bin/sh
# Install the Debian packages given as arguments when any is missing.
# As root: apt-get installs them. Otherwise: print the exact command and fail.
set -eu
command -v dpkg-query >/dev/null 2>&1 || {
    echo "note: no dpkg here; make sure the libraries for: $* are installed" >&2
    exit 0
}
missing=""
for pkg in "$@"; do
    status=$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)
    case "$status" in
        *"install ok installed"*) ;;
        *) missing="$missing $pkg" ;;
    esac
done
[ -z "$missing" ] && exit 0
echo "Installing Debian packages open3d needs:$missing"
if [ "$(id -u)" -ne 0 ]; then
    echo "error: not root, so cannot install them. Run this, then 'make' again:" >&2
    echo "    sudo apt-get update && sudo apt-get install -y$missing" >&2
    exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends $missing
