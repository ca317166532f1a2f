#!/usr/bin/env bash
# The profile-guided release build (`make build-pgo`; `make bench` measures it).
#
# The extension and the core's examples are built instrumented, the command line and
# bench_sim run every shipped example and two generated lines that are not the benchmarks'
# own (one with leakage to earth), and both are built again from what those runs
# measured. The profile guides the compiler's choices (inlining, the order of hot and cold
# code), never the arithmetic: the results are bit for bit those of the plain build (the
# benchmarks' digests tell).
#
# It needs the llvm-profdata of rustc's own LLVM (rustup's llvm-tools, or Debian's
# llvm-NN); without one, the plain release build is made and said so. Either way the
# RUSTFLAGS for the benchmarks' examples are left in target/pgo/rustflags, and their target
# directory is target/pgo/use. A profile serves only the builds it was taken from (a crate's
# symbols differ between the extension, the examples and a build for an explicit target):
# `make wheel` stays the plain build. Its build would need a training of its own, and an
# instrumented wheel does not link with zig (zig cc takes rustc's `-u __llvm_profile_runtime`
# for a file).
set -euo pipefail
cd "$(dirname "$0")/.."
venv=.venv
dir="$PWD/target/pgo"
mkdir -p "$dir"

major=$(rustc -vV | sed -n 's/^LLVM version: \([0-9]*\).*/\1/p')
host=$(rustc -vV | sed -n 's/^host: //p')
profdata=""
for p in "$(rustc --print sysroot)/lib/rustlib/$host/bin/llvm-profdata" "/usr/lib/llvm-$major/bin/llvm-profdata"; do
  if [ -x "$p" ]; then profdata=$p; break; fi
done
if [ -z "$profdata" ]; then
  echo "pgo: no llvm-profdata of LLVM $major (rustup component add llvm-tools, or Debian's llvm-$major): the plain release build" >&2
  : > "$dir/rustflags"
  exec "$venv/bin/maturin" develop --release --quiet --target-dir "$dir/use"
fi

# 1. Instrumented, into a target directory of its own (its flags differ): the extension,
# and the core's examples (the benchmarks' programs), whose build of the core differs enough
# from the extension's that each needs its own profile of it.
rm -rf "$dir/raw" "$dir/train"
mkdir -p "$dir/raw" "$dir/train"
export RUSTFLAGS="-Cprofile-generate=$dir/raw"
"$venv/bin/maturin" develop --release --quiet --target-dir "$dir/gen"
cargo build --release --quiet -p railwatt-core --examples --target-dir "$dir/gen"
unset RUSTFLAGS
rm -f "$dir"/raw/*.profraw # the build scripts' own runs

# 2. The training runs: each through the command line (the core and the Python glue) and
# through bench_sim (recorded and summary only).
examples/fmu-vehicle/build.sh >/dev/null
line=(--length-km 12 --substations 6 --vehicles 18 --hours 1 --seed 7)
python3 benches/gen_double_track.py "${line[@]}" --out-dir "$dir/train/line" >/dev/null
python3 benches/gen_double_track.py "${line[@]}" --rail-earth-s-per-km 1.5 --out-dir "$dir/train/leak" >/dev/null
export LLVM_PROFILE_FILE="$dir/raw/%m_%p.profraw"
for s in examples/*/scenario.toml "$dir"/train/*/scenario.toml; do
  "$venv/bin/railwatt" run "$s" --out "$dir/train/out" --quiet
  "$dir/gen/release/examples/bench_sim" "$s" >/dev/null
done
unset LLVM_PROFILE_FILE
"$profdata" merge -o "$dir/railwatt.profdata" "$dir"/raw/*.profraw

# 3. Optimised from the profile.
echo "-Cprofile-use=$dir/railwatt.profdata" > "$dir/rustflags"
RUSTFLAGS="$(cat "$dir/rustflags")" "$venv/bin/maturin" develop --release --quiet --target-dir "$dir/use"
echo "pgo: built from $(ls "$dir"/raw/*.profraw | wc -l) training runs ($profdata)"
