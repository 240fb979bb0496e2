# Sourced by the peer build scripts: ensure_debian_packages PKG... installs the missing Debian packages with
# apt-get when run as root, and otherwise names them and fails.
ensure_debian_packages() {
  local missing= p
  for p in "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
  [ -z "$missing" ] && return 0
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null
  else
    echo "$0: missing Debian packages:$missing (run as root, or apt-get install them)" >&2
    return 1
  fi
}
