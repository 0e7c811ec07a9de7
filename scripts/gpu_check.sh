#!/usr/bin/env bash
# gpu_check.sh TORCH_DIR [BUILD_DIR] [--data DIR]
# The checks for a GPU machine (docs/gpu.md). NOT yet run on a GPU: written and dry-run on a CPU-only machine.
#   1. configures the trainer-only build (-DPSA_TRAINER_ONLY=ON: common, data, augment, trainer; no PCL, CGAL,
#      OpenCV) against the libtorch in TORCH_DIR (the folder holding TorchConfig.cmake, e.g.
#      libtorch/share/cmake/Torch of a CUDA download) and builds it;
#   2. checks that no PCL, CGAL, VTK or OpenCV library is linked into the trainer binaries;
#   3. checks that torch sees a CUDA device (and reports NCCL);
#   4. runs the sparse-engine exactness tests (CPU against dense conv3d), the CUDA-against-CPU MinkUNet test and
#      the data-parallel tests;
#   5. with --data DIR (DIR/dataset, DIR/clusters, DIR/boxes made on a full build, e.g. by scripts/demo.sh), runs
#      a short psa-train --device cuda (3 steps).
# Exit status: 0 when every step passes, else the number of the first failing step.
set -u
[[ $# -ge 1 ]] || { echo "usage: $0 TORCH_DIR [BUILD_DIR] [--data DIR]" >&2; exit 2; }
torch_dir=$1
shift
build=build-gpu
data=""
while [[ $# -gt 0 ]]; do
  case "$1" in
    --data) data=$2; shift 2 ;;
    *) build=$1; shift ;;
  esac
done
root=$(cd "$(dirname "$0")/.." && pwd)
cd "$root" || exit 1
step() { echo; echo "== gpu_check step $1: $2"; }
fail() { echo "gpu_check: step $1 FAILED: $2" >&2; exit "$1"; }

step 1 "configure + build against $torch_dir"
[[ -f "$torch_dir/TorchConfig.cmake" ]] || fail 1 "$torch_dir has no TorchConfig.cmake"
cmake -S . -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=Release -DPSA_TRAINER_ONLY=ON -DTorch_DIR="$torch_dir" || fail 1 "cmake"
targets="test_trainer_core test_trainer_conv test_trainer_model test_trainer_distributed psa-inspect"
ninja -C "$build" -t targets all | grep -q '^psa-train:' && targets="$targets psa-train"
ninja -C "$build" $targets || fail 1 "build"

step 2 "no PCL/CGAL/VTK/OpenCV in the trainer binaries"
for bin in "$build"/bin/test_trainer_distributed "$build"/bin/psa-train "$build"/bin/psa-inspect; do
  [[ -x "$bin" ]] || continue
  # Direct dependencies: Debian's own libtorch_cpu.so NEEDs OpenCV itself, a libtorch download does not.
  if readelf -d "$bin" | grep NEEDED | grep -Ei 'pcl|cgal|vtk|opencv'; then fail 2 "$bin links one of them"; fi
  ldd "$bin" | grep -Ei 'pcl|cgal|vtk|opencv' | sed 's/^/  (through a dependency) /' | head -3
  echo "$bin: clean"
done
# (build.ninja still names PCL for psa-augment, test_data_pcl and bench_read_frames: declared, never built here.)

step 3 "CUDA visible to torch"
nvidia-smi -L || echo "(no nvidia-smi)"
cuda_line=$("$build"/bin/test_trainer_distributed --gtest_filter='CudaEngine.MinkUNetOnCudaMatchesCpu' 2>&1 | tee /dev/stderr | grep -c 'SKIPPED')
[[ "$cuda_line" == 0 ]] || fail 3 "torch sees no CUDA device (the CUDA test skipped)"

step 4 "exactness + data-parallel tests"
(cd "$build" && ctest --output-on-failure -R 'test_trainer_(core|conv|model|distributed)') || fail 4 "tests"

if [[ -n "$data" ]]; then
  step 5 "psa-train --device cuda, 3 steps"
  [[ -x "$build/bin/psa-train" ]] || fail 5 "psa-train not built"
  out=$(mktemp -d)
  "$build"/bin/psa-train --dataset "$data/dataset" --clusters "$data/clusters" --boxes "$data/boxes" -o "$out/run" \
    --device cuda --stop-after 3 --set optim.max_steps=3 || fail 5 "psa-train"
  tail -n 3 "$out/run/log.jsonl"
  rm -rf "$out"
fi
echo; echo "gpu_check: all steps passed"
