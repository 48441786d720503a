#!/usr/bin/env bash
# Installs the built project into a scratch prefix and builds test/consumer against it.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
build="$(cd "${1:-build}" && pwd)"
prefix="$(mktemp -d)"
trap 'rm -rf "$prefix"' EXIT
cmake --install "$build" --prefix "$prefix/install" > "$prefix/install.log"
cmake -S "$here" -B "$prefix/build" -G Ninja -DCMAKE_PREFIX_PATH="$prefix/install" > "$prefix/configure.log" \
  || { cat "$prefix/configure.log"; exit 1; }
cmake --build "$prefix/build" > "$prefix/build.log" || { cat "$prefix/build.log"; exit 1; }
"$prefix/build/consumer"
# The tools are installed too, and run from the prefix.
for tool in hocp_demo hocp_train hocp_register hocp_compare hocp_recover hocp_bench hocp_make_dataset \
            hocp_check_sensor hocp_check_dataset; do
  "$prefix/install/bin/$tool" --version | grep -q "^$tool: HoCP " || { echo "consumer: $tool is not installed"; exit 1; }
done
[ -f "$prefix/install/share/doc/HoCP/examples/register_object.cpp" ] || { echo "consumer: no examples installed"; exit 1; }
# The Python module is installed beside them (when it was built).
module=$(ls "$prefix"/install/lib/python3/dist-packages/hocp*.so 2>/dev/null || true)
if [ -n "$module" ]; then
  PYTHONPATH="$prefix/install/lib/python3/dist-packages" /usr/bin/python3 -c \
    "import hocp; s = hocp.demo_scene(2); assert s['depth'].shape == (480, 640)" \
    || { echo "consumer: the installed hocp module does not import"; exit 1; }
fi
echo "consumer: 2 passed, 0 failed${module:+ (and the installed Python module imports)}"
