// keep_freed_memory_for_reuse: a freed multi-MB block comes back without page faults (the point of the setting:
// each fault costs ~10 us on our VMs). Each case runs in a forked child, since the setting is process-wide.
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <cstring>

#include "psa/common/memory.hpp"

#if defined(__SANITIZE_ADDRESS__)
#define PSA_TEST_UNDER_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define PSA_TEST_UNDER_ASAN 1
#endif
#endif

namespace {
long minor_faults() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_minflt;
}

// In a child: optionally apply the setting, then allocate, touch and free 12 MB twice; exit status = the page
// faults of the second round, in units of 100 (capped at 200), or 255 if the setting was refused.
int faults_of_second_round(bool keep) {
  const pid_t pid = fork();
  if (pid == 0) {
    if (keep && !psa::keep_freed_memory_for_reuse()) _exit(255);
    constexpr std::size_t kBytes = 12u << 20;
    long faults = 0;
    for (int round = 0; round < 2; ++round) {
      const long before = minor_faults();
      auto* p = static_cast<volatile char*>(std::malloc(kBytes));
      for (std::size_t i = 0; i < kBytes; i += 4096) p[i] = static_cast<char>(i);
      faults = minor_faults() - before;
      std::free(const_cast<char*>(p));
    }
    _exit(static_cast<int>(std::min<long>(faults / 100, 200)));
  }
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}
}  // namespace

TEST(Memory, FreedBlocksAreReusedWithoutPageFaults) {
#if defined(PSA_TEST_UNDER_ASAN)
  GTEST_SKIP() << "AddressSanitizer replaces malloc; mallopt settings do not apply";
#else
  // glibc's default maps a fresh 12 MB block the second time too (3000+ faults: the threshold only rises after
  // the free); with the setting the second block is the first one again.
  const int without = faults_of_second_round(false);
  const int with = faults_of_second_round(true);
  ASSERT_NE(with, 255) << "glibc refused a mallopt setting";
  if (without < 20)  // e.g. transparent huge pages fault 2 MB at a time: nothing to tell apart
    GTEST_SKIP() << "the default allocator's second block faulted only " << without * 100 << "+ pages here";
  EXPECT_EQ(with, 0) << "the second 12 MB block faulted " << with * 100 << "+ pages in again";
#endif
}
