#include <gtest/gtest.h>

#include "psa/common/progress.hpp"

TEST(Progress, RenderShowsCountsAndStatus) {
  psa::Progress p("cluster", 40, psa::ProgressMode::silent);
  p.advance(12);
  p.set_status("loss 0.5");
  const std::string s = p.render();
  EXPECT_NE(s.find("cluster 12/40"), std::string::npos) << s;
  EXPECT_NE(s.find("30.0%"), std::string::npos) << s;
  EXPECT_NE(s.find("loss 0.5"), std::string::npos) << s;
  EXPECT_EQ(p.done(), 12u);
}

TEST(Progress, LinesModeWritesToStderr) {
  testing::internal::CaptureStderr();
  {
    psa::Progress p("x", 2, psa::ProgressMode::lines, 1000.0);
    p.advance();
    p.advance();
  }
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("x 2/2"), std::string::npos) << err;  // the final line on finish()
}

TEST(Progress, SilentWritesNothing) {
  testing::internal::CaptureStderr();
  {
    psa::Progress p("x", 2, psa::ProgressMode::silent);
    p.advance(2);
  }
  EXPECT_EQ(testing::internal::GetCapturedStderr(), "");
}
