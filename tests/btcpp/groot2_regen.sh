#!/bin/sh
# Regenerates tests/btcpp/groot2/ with BehaviorTree.CPP 4.10.0 itself (see README.md,
# "Groot2 reference bytes"). Usage, from the repository root:
#   sh tests/btcpp/groot2_regen.sh BTCPP_SOURCE BTCPP_BUILD [PORT]
# BTCPP_BUILD holds libbehaviortree_cpp.so built with BTCPP_GROOT_INTERFACE=ON.
# Each run binds PORT and PORT+1 (default 21667); runs take ports 2 apart.
set -eu
SRC=$1; BUILD=$2; PORT=${3:-21667}
G=tests/btcpp/groot2
BIN=${TMPDIR:-/tmp}/groot2check
TMP=$(mktemp -d)
g++ -std=c++17 -O1 -I"$SRC/include" -I"$SRC/3rdparty/tinyxml2" tests/btcpp/groot2check.cpp \
    "$SRC/3rdparty/tinyxml2/tinyxml2.cpp" -L"$BUILD" -lbehaviortree_cpp -lzmq \
    -Wl,-rpath,"$BUILD" -o "$BIN"
run() { timeout 60 "$BIN" "$@" "$PORT" ${EXTRA:-}; PORT=$((PORT + 2)); }

# the two built-in trees: every output kept
EXTRA= run "$G/subtrees.xml" "$G" 10
EXTRA="--hook first_try" run "$G/fallback_hook.xml" "$G" 10

# mission trees exported by cosearch, their leaves stand-ins: fulltree.xml and status.txt kept
.venv/bin/cosearch tree export --xml forward_return_land > "$G/mission_models.xml"
.venv/bin/cosearch tree export --xml cobot_search > "$G/mission_cobot_search.xml"
.venv/bin/cosearch tree export --xml object_search > "$G/mission_object_search.xml"
for f in mission_models mission_cobot_search mission_object_search; do
  EXTRA=--models run "$G/$f.xml" "$TMP" 1
  cp "$TMP/$f.fulltree.xml" "$TMP/$f.status.txt" "$G/"
done

# the parity trees of btcheck.cpp, with its enums: fulltree.xml and status.txt kept
mkdir -p "$G/parity"
for x in tests/btcpp/*.xml; do
  f=$(basename "$x" .xml)
  EXTRA="LEFT=1 RIGHT=2" run "$x" "$TMP" 14
  cp "$TMP/$f.fulltree.xml" "$TMP/$f.status.txt" "$G/parity/"
done
rm -rf "$TMP"
