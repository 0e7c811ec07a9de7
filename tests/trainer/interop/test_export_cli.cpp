// psa-export end to end, and psa-finetune started from an exported (Python-format) file: the same run, step for
// step, as from the original backbone.pt.
#include <gtest/gtest.h>

#include <ATen/ATen.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "psa/common/atomic_file.hpp"
#include "psa/trainer/checkpoint.hpp"
#include "psa/trainer/interop/minkunet_layout.hpp"
#include "psa/trainer/interop/torch_save.hpp"
#include "psa/trainer/minkunet.hpp"
#include "psa/trainer/seg/seg_model.hpp"
#include "test_support.hpp"

namespace fs = std::filesystem;
namespace interop = psa::trainer::interop;
using psa::test::run_command;
using psa::test::tool;

namespace {

// One folder for the whole suite, holding a tiny backbone.pt with non-trivial BatchNorm statistics.
const fs::path& suite_dir() {
  static const psa::test::TempDir dir;  // removed at exit
  static const bool written = [] {
    at::manual_seed(21);
    psa::trainer::MinkUNet backbone(psa::trainer::MinkUNetConfig::tiny());
    c10::NoGradGuard no_grad;
    for (auto& b : backbone->named_buffers()) b.value().uniform_(0.5, 1.5);
    psa::trainer::save_checkpoint(*backbone, dir.path() / "backbone.pt");
    return true;
  }();
  (void)written;
  return dir.path();
}

class ExportCli : public ::testing::Test {
 protected:
  static fs::path tmp(const std::string& name) { return suite_dir() / name; }
  static psa::test::CommandResult export_(const std::string& args) { return run_command(tool("psa-export") + " " + args); }
};

std::vector<nlohmann::json> log_lines(const fs::path& run) {
  std::ifstream log(run / "log.jsonl");
  std::vector<nlohmann::json> lines;
  for (std::string line; std::getline(log, line);) lines.push_back(nlohmann::json::parse(line));
  return lines;
}

}  // namespace

TEST_F(ExportCli, WritesTheReferenceLayoutFromABackboneOrARunFolder) {
  auto r = export_(tmp("backbone.pt").string() + " " + tmp("mink.pth").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.err.find("psa-ssl checkpoint"), std::string::npos) << r.err;
  auto sd = interop::read_torch_save_state_dict(tmp("mink.pth"));
  EXPECT_EQ(sd.wrapper, "model");
  EXPECT_EQ(sd.tensors.front().name, "stem.0.kernel");
  EXPECT_EQ(sd.tensors.size(), interop::minkunet_layout(psa::trainer::MinkUNetConfig::tiny()).size());

  fs::create_directories(tmp("run"));
  fs::copy_file(tmp("backbone.pt"), tmp("run") / "backbone.pt");
  r = export_("-q " + tmp("run").string() + " " + tmp("bare.pth").string() + " --wrap none --prefix module.trunk.0.");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  sd = interop::read_torch_save_state_dict(tmp("bare.pth"));
  EXPECT_EQ(sd.wrapper, "");
  EXPECT_EQ(sd.tensors.front().name, "module.trunk.0.stem.0.kernel");

  // And back: the Python file into a backbone.pt, equal tensor for tensor.
  r = export_("-q " + tmp("bare.pth").string() + " " + tmp("back.pt").string() + " --layout backbone");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = psa::trainer::load_minkunet(tmp("backbone.pt")), b = psa::trainer::load_minkunet(tmp("back.pt"));
  const auto pb = b->named_buffers();
  for (const auto& item : a->named_buffers()) EXPECT_TRUE(at::equal(item.value(), *pb.find(item.key()))) << item.key();
  const auto qb = b->named_parameters();
  for (const auto& item : a->named_parameters()) EXPECT_TRUE(at::equal(item.value(), *qb.find(item.key()))) << item.key();
}

TEST_F(ExportCli, ListsTheMapping) {
  const auto r = export_("--list reference");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 295);  // header + 294 reference tensors
  EXPECT_NE(r.out.find("down1_block1.conv1.conv.weight\tstage1.1.net.0.kernel\t[27, 32, 32]\t[27, 32, 32]"), std::string::npos);
  EXPECT_NE(r.out.find("down2_block1.shortcut.conv.weight\tstage2.1.downsample.0.kernel\t[1, 32, 64]\t[32, 64]"), std::string::npos);
  EXPECT_NE(r.out.find("-\tup4.1.1.net.4.bn.num_batches_tracked\t-\t[]"), std::string::npos);
}

TEST_F(ExportCli, BadInputExitsOneWithTheKeysAndUsageErrorsTwo) {
  psa::write_file_atomic(tmp("truncated.pth"), psa::read_file(tmp("mink.pth")).substr(0, 3000));
  auto r = export_("-q " + tmp("truncated.pth").string() + " " + tmp("x.pth").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("truncated.pth"), std::string::npos) << r.err;

  interop::write_torch_save_state_dict({{"features.0.weight", at::zeros({64, 3, 3, 3})}, {"classifier.weight", at::zeros({10, 64})}},
                                       "model", tmp("vgg.pth"));
  r = export_("-q " + tmp("vgg.pth").string() + " " + tmp("x.pth").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("\"features.0.weight\", \"classifier.weight\""), std::string::npos) << r.err;

  interop::TorchSaveStateDict sd = interop::read_torch_save_state_dict(tmp("mink.pth"));
  sd.tensors.erase(sd.tensors.begin() + 6);  // stem.3.kernel
  interop::write_torch_save_state_dict(sd.tensors, "model", tmp("missing.pth"));
  r = export_("-q " + tmp("missing.pth").string() + " " + tmp("x.pth").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("missing key(s) \"stem.3.kernel\""), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.pth"), std::string::npos) << r.err;
  EXPECT_FALSE(fs::exists(tmp("x.pth")));

  EXPECT_EQ(export_(tmp("backbone.pt").string() + " " + tmp("x.pth").string() + " --layout onnx").exit_code, 2);
  EXPECT_EQ(export_(tmp("backbone.pt").string() + " " + tmp("x.pth").string() + " --axes yxz").exit_code, 2);
  EXPECT_EQ(export_(tmp("backbone.pt").string()).exit_code, 2);
  EXPECT_EQ(export_("--list nosuchvariant").exit_code, 2);
}

TEST_F(ExportCli, FinetuningFromTheExportedFileEqualsFinetuningFromTheBackbone) {
  const fs::path data = tmp("data");
  auto r = run_command(tool("psa-synth") + " -q --out " + data.string() + " --sequences 1 --frames 2 --sensor nusc32 --seed 5");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto finetune = [&](const fs::path& pretrained, const fs::path& out) {
    return run_command(tool("psa-finetune") + " -q --threads 1 --dataset " + data.string() + " --out " + out.string() +
                       " --pretrained " + pretrained.string() +
                       " --labels-percent 100 --set train.batch_size=2 --set data.max_points=2000 --set train.max_steps=3"
                       " --set train.lr=0.05 --set train.seed=3");
  };
  r = finetune(tmp("backbone.pt"), tmp("ft_native"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  r = finetune(tmp("mink.pth"), tmp("ft_python"));
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto a = log_lines(tmp("ft_native")), b = log_lines(tmp("ft_python"));
  ASSERT_EQ(a.size(), 3u);
  ASSERT_EQ(b.size(), a.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i]["loss"].get<double>(), b[i]["loss"].get<double>()) << "step " << i + 1;
    EXPECT_EQ(a[i]["grad_norm"].dump(), b[i]["grad_norm"].dump()) << "step " << i + 1;
  }
  namespace seg = psa::trainer::seg;
  const seg::SegModel ma = seg::load_seg_model(tmp("ft_native") / "model.pt"), mb = seg::load_seg_model(tmp("ft_python") / "model.pt");
  const auto pb = mb->named_parameters();
  for (const auto& item : ma->named_parameters()) EXPECT_TRUE(at::equal(item.value(), *pb.find(item.key()))) << item.key();

  // The fine-tuned backbone leaves psa-finetune's model.pt the same way.
  r = export_("-q " + (tmp("ft_native") / "model.pt").string() + " " + tmp("finetuned.pth").string() + " --layout native");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const interop::TorchSaveStateDict exported = interop::read_torch_save_state_dict(tmp("finetuned.pth"));
  const auto backbone = ma->backbone()->named_parameters();
  std::size_t compared = 0;
  for (const auto& t : exported.tensors)
    if (const at::Tensor* p = backbone.find(t.name)) {
      EXPECT_TRUE(at::equal(t.value, *p)) << t.name;
      ++compared;
    }
  EXPECT_EQ(compared, backbone.size());
}
