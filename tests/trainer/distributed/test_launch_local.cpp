// scripts/launch_local.sh end to end: it starts this test binary twice as ranks that find each other through
// the environment it sets (WORLD_SIZE, RANK, MASTER_ADDR, MASTER_PORT: the TCPStore path), prefixes their
// output, and turns one rank's failure into the job's exit status, killing the rest.
#include <ATen/ATen.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>

#include "psa/trainer/distributed/process_group_collectives.hpp"
#include "test_support.hpp"

namespace psa::trainer {
namespace {

// Only meaningful as a rank under the launcher; skipped in a normal test run.
TEST(LaunchedRank, SumsOverATcpStoreFromTheEnvironment) {
  if (std::getenv("WORLD_SIZE") == nullptr) GTEST_SKIP() << "runs as a rank of LaunchLocal.* (scripts/launch_local.sh)";
  DistributedOptions given;
  given.timeout_s = 30;
  const DistributedOptions o = resolve_distributed_options(given);
  const auto collectives = make_collectives(o);
  const double sum = collectives->all_reduce_sum(at::full({1}, o.rank + 1.0, at::kDouble)).item<double>();
  EXPECT_EQ(sum, o.world_size * (o.world_size + 1) / 2.0);
  std::printf("rank %d of %d: sum %g\n", o.rank, o.world_size, sum);
}

std::string launcher() { return std::string(PSA_SOURCE_DIR) + "/scripts/launch_local.sh"; }

TEST(LaunchLocal, RanksMeetThroughTheEnvironment) {
  const std::string self = std::filesystem::read_symlink("/proc/self/exe").string();
  const std::string port = std::to_string(20000 + getpid() % 20000);
  const auto r = test::run_command(launcher() + " 2 --port " + port + " -- " + self + " --gtest_filter=LaunchedRank.*");
  EXPECT_EQ(r.exit_code, 0) << r.out << r.err;
  EXPECT_NE(r.out.find("[rank 0] rank 0 of 2: sum 3"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("[rank 1] rank 1 of 2: sum 3"), std::string::npos) << r.out;
}

TEST(LaunchLocal, OneFailureStopsTheOthersAndSetsTheStatus) {
  const auto start = std::chrono::steady_clock::now();
  const auto r = test::run_command(launcher() + " 3 -- sh -c 'if [ $RANK = 2 ]; then exit 5; fi; sleep 60'");
  EXPECT_EQ(r.exit_code, 5) << r.out << r.err;
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(), 40.0) << "the sleeping ranks were not killed";
  EXPECT_NE(r.err.find("rank 2 exited with status 5"), std::string::npos) << r.err;
  EXPECT_EQ(test::run_command(launcher() + " 0 -- true").exit_code, 2);
  EXPECT_EQ(test::run_command(launcher() + " 2 true").exit_code, 2);
}

}  // namespace
}  // namespace psa::trainer
