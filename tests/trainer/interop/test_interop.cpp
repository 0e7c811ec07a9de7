// Python interop of MinkUNet weights: torch.save files read (files written by Python's torch.save, committed in
// fixtures/) and written, the reference (MinkowskiEngine) name and kernel layout, the import's strict report,
// and round trips that must be bit-identical.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <fstream>
#include <map>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/interop/backbone_export.hpp"
#include "psa/trainer/interop/minkunet_layout.hpp"
#include "psa/trainer/interop/python_checkpoint.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/minkunet.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace interop = psa::trainer::interop;
using psa::trainer::MinkUNet;
using psa::trainer::MinkUNetConfig;

namespace {

const fs::path kHere = PSA_INTEROP_DIR;

// The value make_python_fixtures.py puts at flat position j of the index-th tensor.
at::Tensor fixture_values(std::int64_t index, at::IntArrayRef shape, at::ScalarType type) {
  std::int64_t numel = 1;
  for (auto s : shape) numel *= s;
  if (!at::isFloatingType(type)) return at::full(shape, index + 1, at::TensorOptions().dtype(type));
  const at::Tensor j = at::arange(numel, at::kDouble);
  return ((index * 131 + j * 7).fmod(101) / 101 - 0.5).reshape(shape).to(type);
}

// The MinkUNet of fixtures/tiny_minkowski.pth.
MinkUNetConfig fixture_config() {
  MinkUNetConfig c = MinkUNetConfig::tiny();
  c.widths = {4, 4, 8, 8, 8, 8, 8, 4, 4};
  return c;
}

MinkUNet random_model(const MinkUNetConfig& config, std::uint64_t seed) {
  at::manual_seed(seed);
  MinkUNet model(config);
  // Non-trivial BatchNorm statistics and affine terms, so a round trip that loses them shows.
  c10::NoGradGuard no_grad;
  for (auto& b : model->named_buffers()) b.value().uniform_(0.5, 1.5);
  for (auto& p : model->named_parameters())
    if (p.value().dim() == 1) p.value().uniform_(-1, 1);
  return model;
}

std::map<std::string, at::Tensor> tensors_of(const MinkUNet& model) {
  std::map<std::string, at::Tensor> out;
  for (const auto& p : model->named_parameters()) out[p.key()] = p.value();
  for (const auto& b : model->named_buffers()) out[b.key()] = b.value();
  return out;
}

void expect_bit_identical(const MinkUNet& a, const MinkUNet& b) {
  const auto ta = tensors_of(a), tb = tensors_of(b);
  ASSERT_EQ(ta.size(), tb.size());
  for (const auto& [name, t] : ta) EXPECT_TRUE(at::equal(t, tb.at(name))) << name;
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const psa::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(TorchSaveFile, ReadsAPythonModuleStateDict) {
  // An OrderedDict with _metadata (BUILD), Parameters (_rebuild_parameter), a one-element num_batches_tracked.
  const auto sd = interop::read_torch_save_state_dict(kHere / "fixtures/module_state_dict.pth");
  EXPECT_EQ(sd.wrapper, "");
  std::vector<std::string> names;
  for (const auto& t : sd.tensors) names.push_back(t.name);
  EXPECT_EQ(names, (std::vector<std::string>{"0.weight", "0.bias", "1.weight", "1.bias", "1.running_mean", "1.running_var",
                                             "1.num_batches_tracked"}));
  for (std::size_t i = 0; i < sd.tensors.size(); ++i) {
    const at::Tensor& t = sd.tensors[i].value;
    EXPECT_TRUE(at::equal(t, fixture_values(static_cast<std::int64_t>(i), t.sizes(), t.scalar_type()))) << names[i];
  }
  EXPECT_EQ(sd.tensors[0].value.sizes(), (at::IntArrayRef{3, 2}));
  EXPECT_EQ(sd.tensors[6].value.scalar_type(), at::kLong);
  EXPECT_EQ(sd.tensors[6].value.dim(), 0);
}

TEST(TorchSaveFile, ReadsViewsOfSharedStoragesAndSkipsTheRest) {
  const auto sd = interop::read_torch_save_state_dict(kHere / "fixtures/wrapped_views.pth");
  EXPECT_EQ(sd.wrapper, "model");
  EXPECT_EQ(sd.skipped, (std::vector<std::string>{"epoch", "optimizer"}));
  std::map<std::string, at::Tensor> t;
  for (const auto& e : sd.tensors) t[e.name] = e.value;
  const at::Tensor base = at::arange(12, at::kFloat);
  EXPECT_TRUE(at::equal(t.at("offset"), base.slice(0, 2, 5)));
  EXPECT_TRUE(at::equal(t.at("transposed"), base.view({3, 4}).t()));
  EXPECT_TRUE(t.at("transposed").is_contiguous());
  EXPECT_TRUE(at::equal(t.at("longs"), at::arange(5, at::kLong) - 2));
  EXPECT_TRUE(at::equal(t.at("doubles"), at::linspace(-1, 1, 4, at::kDouble)));
  EXPECT_EQ(t.at("scalar").dim(), 0);
  EXPECT_EQ(t.at("scalar").item<float>(), 3.25f);
}

TEST(TorchSaveFile, WritesWhatItReads) {
  psa::test::TempDir dir;
  interop::TensorList list = {{"b.kernel", at::randn({2, 3, 4})}, {"a.count", at::tensor(7, at::kLong)},
                              {"strided", at::arange(6, at::kDouble).view({2, 3}).t()}};
  for (const std::string wrapper : {"", "model"}) {
    const fs::path file = dir.path() / ("w" + wrapper + ".pth");
    interop::write_torch_save_state_dict(list, wrapper, file);
    EXPECT_EQ(interop::checkpoint_file_kind(file), interop::CheckpointFileKind::torch_save);
    const auto back = interop::read_torch_save_state_dict(file);
    EXPECT_EQ(back.wrapper, wrapper);
    ASSERT_EQ(back.tensors.size(), list.size());
    for (std::size_t i = 0; i < list.size(); ++i) {
      EXPECT_EQ(back.tensors[i].name, list[i].name);  // order kept
      EXPECT_TRUE(at::equal(back.tensors[i].value, list[i].value)) << list[i].name;
    }
  }
  const std::string twice = error_of([&] { interop::write_torch_save_state_dict({list[0], list[0]}, "", dir.path() / "x.pth"); });
  EXPECT_NE(twice.find("appears twice"), std::string::npos) << twice;
}

TEST(TorchSaveFile, BadFilesNameTheFile) {
  psa::test::TempDir dir;
  psa::write_file_atomic(dir.path() / "text.pth", std::string("not a zip"));
  std::string message = error_of([&] { (void)interop::read_torch_save_state_dict(dir.path() / "text.pth"); });
  EXPECT_NE(message.find("text.pth"), std::string::npos) << message;
  EXPECT_NE(message.find("not a PyTorch zip file"), std::string::npos) << message;
  // Truncated: the first half of a real file.
  const std::string bytes = psa::read_file(kHere / "fixtures/module_state_dict.pth");
  psa::write_file_atomic(dir.path() / "half.pth", bytes.substr(0, bytes.size() / 2));
  EXPECT_EQ(interop::checkpoint_file_kind(dir.path() / "half.pth"), interop::CheckpointFileKind::other);
  message = error_of([&] { (void)interop::read_torch_save_state_dict(dir.path() / "half.pth"); });
  EXPECT_NE(message.find("half.pth"), std::string::npos) << message;
  // A libtorch archive (our backbone.pt) is not a torch.save file.
  psa::trainer::save_checkpoint(*MinkUNet(MinkUNetConfig::tiny()), dir.path() / "backbone.pt");
  EXPECT_EQ(interop::checkpoint_file_kind(dir.path() / "backbone.pt"), interop::CheckpointFileKind::psa_archive);
  // No state_dict inside.
  interop::write_torch_save_state_dict({}, "", dir.path() / "empty.pth");
  message = error_of([&] { (void)interop::read_torch_save_state_dict(dir.path() / "empty.pth"); });
  EXPECT_NE(message.find("no state_dict inside"), std::string::npos) << message;
}

TEST(MinkowskiLayout, MatchesTheReferenceStateDictKeyForKeyAndShapeForShape) {
  // reference_minkunet_state_dict.txt lists the reference network's state_dict (written by reference_minkunet.py).
  std::ifstream in(kHere / "reference_minkunet_state_dict.txt");
  std::vector<std::pair<std::string, std::string>> expected;
  for (std::string line; std::getline(in, line);) expected.emplace_back(line.substr(0, line.find('\t')), line.substr(line.find('\t') + 1));
  ASSERT_EQ(expected.size(), 294u);
  const MinkUNet model = random_model(MinkUNetConfig::reference(), 1);
  const interop::TensorList exported = interop::export_minkunet(*model, {});
  ASSERT_EQ(exported.size(), expected.size());
  for (std::size_t i = 0; i < exported.size(); ++i) {
    EXPECT_EQ(exported[i].name, expected[i].first) << i;
    EXPECT_EQ(interop::shape_text(exported[i].value.sizes()), expected[i].second) << exported[i].name;
  }
}

TEST(MinkowskiLayout, CoversEveryTensorOfOursOnce) {
  for (const MinkUNetConfig& config : {MinkUNetConfig::reference(), MinkUNetConfig::tiny(3), fixture_config()}) {
    const auto ours = tensors_of(MinkUNet(config));
    std::map<std::string, int> seen;
    for (const auto& e : interop::minkunet_layout(config))
      if (!e.native.empty()) ++seen[e.native];
    EXPECT_EQ(seen.size(), ours.size());
    for (const auto& [name, t] : ours) EXPECT_EQ(seen[name], 1) << name;
  }
}

TEST(MinkowskiLayout, KernelOffsetsReverseTheirAxes) {
  // Our offset (kx, ky, kz) sits at (kx*3 + ky)*3 + kz; MinkowskiEngine, fed (x, y, z) coordinates, advances x
  // fastest: (kz*3 + ky)*3 + kx. Fed (z, y, x) coordinates its order is ours.
  const at::Tensor ours = at::arange(27, at::kFloat).view({27, 1, 1});
  const at::Tensor mink = interop::kernel_to_minkowski(ours, 3, interop::VoxelAxes::xyz);
  for (int kx = 0; kx < 3; ++kx)
    for (int ky = 0; ky < 3; ++ky)
      for (int kz = 0; kz < 3; ++kz)
        EXPECT_EQ(mink[(kz * 3 + ky) * 3 + kx].item<float>(), static_cast<float>((kx * 3 + ky) * 3 + kz));
  EXPECT_TRUE(at::equal(interop::kernel_from_minkowski(mink, 3, interop::VoxelAxes::xyz), ours));
  EXPECT_TRUE(at::equal(interop::kernel_to_minkowski(ours, 3, interop::VoxelAxes::zyx), ours));
  const at::Tensor two = at::randn({8, 3, 5});
  EXPECT_TRUE(at::equal(interop::kernel_from_minkowski(interop::kernel_to_minkowski(two, 2, interop::VoxelAxes::xyz), 2,
                                                       interop::VoxelAxes::xyz), two));
  EXPECT_EQ(interop::kernel_to_minkowski(at::randn({1, 3, 5}), 1, interop::VoxelAxes::xyz).sizes(), (at::IntArrayRef{3, 5}));
  EXPECT_NE(error_of([] { (void)interop::kernel_to_minkowski(at::randn({9, 3, 5}), 3, interop::VoxelAxes::xyz); }), "");
}

TEST(MinkowskiLayout, ReadsTheReferenceNetworkAsPythonSavedIt) {
  // tiny_minkowski.pth: torch.save of the reference module tree (Parameters in OrderedDicts with _metadata) under
  // "state_dict" with the prefix "module.trunk.0.", a head beside it, and an argparse.Namespace.
  const fs::path file = kHere / "fixtures/tiny_minkowski.pth";
  const auto checkpoint = interop::read_python_checkpoint(file);
  EXPECT_EQ(checkpoint.state.wrapper, "state_dict");
  EXPECT_EQ(checkpoint.state.skipped, (std::vector<std::string>{"epoch", "args"}));
  EXPECT_EQ(checkpoint.layout.layout, interop::StateDictLayout::minkowski);
  EXPECT_EQ(checkpoint.layout.prefix, "module.trunk.0.");
  EXPECT_EQ(checkpoint.layout.config, fixture_config());
  EXPECT_EQ(psa::trainer::read_checkpoint_config(file), fixture_config());

  // The file's key order is the reference's registration order, which our layout table reproduces.
  const auto layout = interop::minkunet_layout(fixture_config());
  ASSERT_EQ(checkpoint.state.tensors.size(), layout.size() + 1);
  for (std::size_t i = 0; i < layout.size(); ++i) EXPECT_EQ(checkpoint.state.tensors[i].name, "module.trunk.0." + layout[i].reference);

  // Every imported tensor is the fixture's value, moved into our kernel layout.
  MinkUNet model(fixture_config());
  psa::trainer::load_checkpoint(*model, file);
  const auto ours = tensors_of(model);
  for (std::size_t i = 0; i < layout.size(); ++i) {
    if (layout[i].native.empty()) continue;
    const at::Tensor& t = ours.at(layout[i].native);
    const at::Tensor reference_shaped = layout[i].kernel_size > 0 ? interop::kernel_to_minkowski(t, layout[i].kernel_size, interop::VoxelAxes::xyz) : t;
    const at::Tensor expected = fixture_values(static_cast<std::int64_t>(i), reference_shaped.sizes(), at::kFloat);
    EXPECT_TRUE(at::equal(reference_shaped, expected)) << layout[i].native;
  }
}

TEST(MinkowskiLayout, RoundTripsAreBitIdentical) {
  psa::test::TempDir dir;
  const MinkUNet original = random_model(MinkUNetConfig::tiny(), 7);
  for (const auto layout : {interop::StateDictLayout::minkowski, interop::StateDictLayout::native})
    for (const auto axes : {interop::VoxelAxes::xyz, interop::VoxelAxes::zyx}) {
      interop::ExportOptions options;
      options.layout = layout;
      options.axes = axes;
      options.prefix = "module.trunk.0.";
      const fs::path file = dir.path() / "rt.pth";
      interop::write_torch_save_state_dict(interop::export_minkunet(*original, options), "model", file);
      const MinkUNet back = interop::load_python_minkunet(file, axes);
      EXPECT_EQ(back->config(), original->config());
      expect_bit_identical(original, back);
    }
  // The same through psa-export's library call: backbone.pt -> minkowski .pth -> backbone.pt.
  psa::trainer::save_checkpoint(*original, dir.path() / "backbone.pt");
  interop::BackboneExportRequest to_python;
  to_python.input = dir.path() / "backbone.pt";
  to_python.output = dir.path() / "mink.pth";
  EXPECT_EQ(interop::export_backbone(to_python).tensors, interop::minkunet_layout(MinkUNetConfig::tiny()).size());
  interop::BackboneExportRequest back_home;
  back_home.input = dir.path() / "mink.pth";
  back_home.output = dir.path() / "again.pt";
  back_home.layout = "backbone";
  interop::export_backbone(back_home);
  expect_bit_identical(original, psa::trainer::load_minkunet(dir.path() / "again.pt"));
}

TEST(MinkowskiLayout, StrictImportReportsMissingUnexpectedAndMisshapenKeys) {
  psa::test::TempDir dir;
  const MinkUNet model = random_model(MinkUNetConfig::tiny(), 3);
  const interop::TensorList full = interop::export_minkunet(*model, {});
  auto import_error = [&](const interop::TensorList& list) {
    const fs::path file = dir.path() / "bad.pth";
    interop::write_torch_save_state_dict(list, "model", file);
    return error_of([&] {
      MinkUNet target(MinkUNetConfig::tiny());
      psa::trainer::load_checkpoint(*target, file);
    });
  };
  interop::TensorList list = full;
  list.erase(list.begin() + 1);  // stem.1.bn.weight
  std::string message = import_error(list);
  EXPECT_NE(message.find("missing key(s) \"stem.1.bn.weight\""), std::string::npos) << message;
  EXPECT_NE(message.find("bad.pth"), std::string::npos) << message;

  list = full;
  list.push_back({"stage1.0.net.0.bias", at::zeros({8})});
  message = import_error(list);
  EXPECT_NE(message.find("unexpected key(s) \"stage1.0.net.0.bias\""), std::string::npos) << message;

  // A stem 9 wide describes another network than the model's.
  list = full;
  list[0].value = at::zeros({27, 4, 9});
  message = import_error(list);
  EXPECT_NE(message.find("holds a MinkUNet with in 4, widths [9, 8, 16"), std::string::npos) << message;

  list = full;
  for (auto& e : list)
    if (e.name == "stage2.1.net.3.kernel") e.value = at::zeros({27, 16, 15});
  message = import_error(list);
  EXPECT_NE(message.find("size mismatch for stage2.1.net.3.kernel: the file has [27, 16, 15], the model needs [27, 16, 16]"),
            std::string::npos) << message;

  // num_batches_tracked may be absent; keys outside the prefix (heads) are not looked at.
  list.clear();
  for (const auto& e : full)
    if (e.name.find("num_batches_tracked") == std::string::npos) list.push_back({"backbone." + e.name, e.value});
  list.push_back({"head.weight", at::zeros({3, 3})});
  EXPECT_EQ(import_error(list), "");

  // Another architecture altogether.
  message = import_error({{"conv1.weight", at::zeros({64, 3, 7, 7})}, {"fc.weight", at::zeros({10, 64})}});
  EXPECT_NE(message.find("not a MinkUNet state_dict"), std::string::npos) << message;
  EXPECT_NE(message.find("\"conv1.weight\", \"fc.weight\""), std::string::npos) << message;

  // A configuration other than the model's.
  const fs::path file = dir.path() / "reference.pth";
  interop::write_torch_save_state_dict(interop::export_minkunet(*MinkUNet(MinkUNetConfig::minkunet14()), {}), "", file);
  message = error_of([&] {
    MinkUNet target(MinkUNetConfig::tiny());
    psa::trainer::load_checkpoint(*target, file);
  });
  EXPECT_NE(message.find("the model has in 4, widths [8"), std::string::npos) << message;
}
