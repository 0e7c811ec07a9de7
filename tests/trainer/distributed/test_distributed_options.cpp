// DistributedOptions: command line over torchrun variables over Slurm variables over defaults, and the checks.
#include <gtest/gtest.h>

#include <map>

#include "psa/common/error.hpp"
#include "psa/trainer/distributed/distributed_options.hpp"
#include "psa/trainer/distributed/process_group_collectives.hpp"

namespace psa::trainer {
namespace {

EnvLookup env_of(std::map<std::string, std::string> vars) {
  return [vars](const char* name) -> std::optional<std::string> {
    auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

TEST(DistributedOptions, DefaultsToOneProcess) {
  const DistributedOptions o = resolve_distributed_options({}, env_of({}));
  EXPECT_EQ(o.world_size, 1);
  EXPECT_EQ(o.rank, 0);
  EXPECT_EQ(o.local_rank, 0);
  EXPECT_EQ(o.master_addr, "127.0.0.1");
  EXPECT_EQ(o.master_port, 29500);
  EXPECT_FALSE(o.distributed());
}

TEST(DistributedOptions, TorchrunVariables) {
  const DistributedOptions o = resolve_distributed_options(
      {}, env_of({{"WORLD_SIZE", "4"}, {"RANK", "3"}, {"LOCAL_RANK", "1"}, {"MASTER_ADDR", "node7"}, {"MASTER_PORT", "1234"},
                  {"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "5"}}));
  EXPECT_EQ(o.world_size, 4);
  EXPECT_EQ(o.rank, 3);
  EXPECT_EQ(o.local_rank, 1);
  EXPECT_EQ(o.master_addr, "node7");
  EXPECT_EQ(o.master_port, 1234);
  EXPECT_TRUE(o.distributed());
  EXPECT_NE(o.describe().find("rank 3 of 4"), std::string::npos) << o.describe();
  EXPECT_NE(o.describe().find("node7:1234"), std::string::npos) << o.describe();
}

TEST(DistributedOptions, SlurmFallbackAndCommandLineWins) {
  const auto env = env_of({{"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "5"}, {"SLURM_LOCALID", "1"}, {"MASTER_ADDR", "n1"}});
  DistributedOptions o = resolve_distributed_options({}, env);
  EXPECT_EQ(o.world_size, 8);
  EXPECT_EQ(o.rank, 5);
  EXPECT_EQ(o.local_rank, 1);
  DistributedOptions given;
  given.world_size = 2;
  given.rank = 1;
  given.master_port = 4000;
  o = resolve_distributed_options(given, env);
  EXPECT_EQ(o.world_size, 2);
  EXPECT_EQ(o.rank, 1);
  EXPECT_EQ(o.master_port, 4000);
}

TEST(DistributedOptions, RejectsBadValuesWithNumbers) {
  try {
    resolve_distributed_options({}, env_of({{"WORLD_SIZE", "2"}, {"RANK", "2"}}));
    FAIL() << "rank 2 of 2 accepted";
  } catch (const UsageError& e) {
    EXPECT_NE(std::string(e.what()).find("RANK must lie in [0, 2)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(resolve_distributed_options({}, env_of({{"WORLD_SIZE", "two"}})), UsageError);
  EXPECT_THROW(resolve_distributed_options({}, env_of({{"WORLD_SIZE", "0"}})), UsageError);
  EXPECT_THROW(resolve_distributed_options({}, env_of({{"MASTER_PORT", "70000"}})), UsageError);
  DistributedOptions bad_timeout;
  bad_timeout.timeout_s = 0;
  EXPECT_THROW(resolve_distributed_options(bad_timeout, env_of({})), UsageError);
  // Several nodes and nowhere to meet: an error now instead of a hang at the rendezvous.
  EXPECT_THROW(resolve_distributed_options({}, env_of({{"SLURM_NTASKS", "8"}, {"SLURM_PROCID", "0"}, {"SLURM_NNODES", "2"}})), UsageError);
  EXPECT_THROW(parse_distributed_backend("mpi"), UsageError);
  EXPECT_EQ(parse_distributed_backend("nccl"), DistributedBackend::nccl);
}

TEST(DistributedOptions, NcclNeedsACudaBuild) {
  DistributedOptions o = resolve_distributed_options({}, env_of({}));
  o.backend = DistributedBackend::nccl;
  if (nccl_available()) GTEST_SKIP() << "this libtorch has NCCL";
  EXPECT_THROW(make_collectives(o), UsageError);
  o.backend = DistributedBackend::gloo;
  EXPECT_EQ(make_collectives(o)->world_size(), 1);
}

}  // namespace
}  // namespace psa::trainer
