// Test helper for test_python_interop.py (not a test itself): writes a reference-size MinkUNet with random
// weights and BatchNorm statistics as DIR/backbone.pt, and DIR/conv.pth with our engine's output of two of its
// convolutions on a fixed random voxel set, for the Python side to recompute in MinkowskiEngine's convention:
//   coordinates [N, 3] int64 (x, y, z) and features [N, 4]; stem_out = the 3^3 stem convolution of them;
//   coarse_coordinates [M, 3] on the stride-2 grid, down_in [N, 32] and down_out = the 2^3 stride-2 convolution of
//   stage 1 applied to down_in.
#include <ATen/ATen.h>

#include <cstdio>
#include <map>

#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/sparse_conv.hpp"
#include "../trainer_test_util.hpp"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: interop_probe DIR\n");
    return 2;
  }
  const std::filesystem::path dir = argv[1];
  namespace tr = psa::trainer;
  at::manual_seed(11);
  tr::MinkUNet model(tr::MinkUNetConfig::reference());
  std::map<std::string, at::Tensor> weights;
  {
    c10::NoGradGuard no_grad;
    for (auto& b : model->named_buffers()) b.value().uniform_(0.5, 1.5);
    for (auto& p : model->named_parameters()) {
      if (p.value().dim() == 1) p.value().uniform_(-1, 1);
      weights[p.key()] = p.value();
    }
  }
  tr::save_checkpoint(*model, dir / "backbone.pt");

  const at::Tensor coordinates = tr::test_util::random_coordinates(1, 9, 0.3, {0, 3, 1}, 5);
  const at::Tensor features = at::randn({coordinates.size(0), 4});
  at::NoGradGuard no_grad;
  const tr::SparseTensor input(coordinates, features);
  const tr::SparseTensor stem = tr::sparse_conv(input, weights.at("stem1.conv.weight"), {3, 1, 1, false});
  const at::Tensor down_in = at::randn({coordinates.size(0), 32});
  const tr::SparseTensor down = tr::sparse_conv(input.with_features(down_in), weights.at("down1.conv.weight"), {2, 2, 1, false});
  tr::interop::write_torch_save_state_dict({{"coordinates", input.coordinates().slice(1, 1).to(at::kLong)},
                                            {"features", features},
                                            {"stem_out", stem.features()},
                                            {"coarse_coordinates", down.coordinates().slice(1, 1).to(at::kLong)},
                                            {"down_in", down_in},
                                            {"down_out", down.features()}},
                                           "", dir / "conv.pth");
  return 0;
}
