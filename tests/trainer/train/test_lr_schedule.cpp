// The cosine schedule: endpoints, midpoint, per-epoch stepping, warm-up, clamping and parameter checks.
#include <gtest/gtest.h>

#include <cmath>

#include "psa/common/error.hpp"
#include "psa/trainer/train/lr_schedule.hpp"

namespace psa::trainer::train {
namespace {

CosineScheduleParams params(std::int64_t total, std::int64_t per_epoch = 1) {
  CosineScheduleParams p;
  p.base_lr = 0.12;
  p.eta_min_ratio = 1e-3;
  p.total_steps = total;
  p.steps_per_epoch = per_epoch;
  return p;
}

TEST(CosineSchedule, StartsAtBaseEndsAtEtaMinAndHalfwayIsTheMean) {
  const CosineSchedule s(params(100));
  EXPECT_DOUBLE_EQ(s.lr_at(0), 0.12);
  EXPECT_DOUBLE_EQ(s.lr_at(100), 0.12 * 1e-3);
  EXPECT_NEAR(s.lr_at(50), 0.5 * (0.12 + 0.12e-3), 1e-15);
  EXPECT_DOUBLE_EQ(s.lr_at(1000), 0.12e-3);  // past the end: the floor
  EXPECT_DOUBLE_EQ(s.lr_at(-5), 0.12);
  for (int t = 1; t <= 100; ++t) EXPECT_LT(s.lr_at(t), s.lr_at(t - 1)) << t;
}

TEST(CosineSchedule, FineTuneFloorEqualsTheReferenceFormula) {
  CosineScheduleParams p = params(40);
  p.base_lr = 0.24;
  p.eta_min_ratio = 1e-5;
  const CosineSchedule s(p);
  for (int t = 0; t <= 40; ++t) {
    const double reference = 0.24 * ((1 - 1e-5) * 0.5 * (1 + std::cos(M_PI * t / 40.0)) + 1e-5);
    EXPECT_NEAR(s.lr_at(t), reference, 1e-15) << t;
  }
}

TEST(CosineSchedule, PerEpochSteppingHoldsTheRateWithinAnEpoch) {
  CosineScheduleParams p = params(30, 10);
  p.stepping = ScheduleStepping::per_epoch;
  const CosineSchedule s(p);
  const CosineSchedule per_iteration(params(30, 10));
  for (int t = 0; t < 10; ++t) EXPECT_DOUBLE_EQ(s.lr_at(t), 0.12);
  for (int t = 10; t < 20; ++t) EXPECT_DOUBLE_EQ(s.lr_at(t), per_iteration.lr_at(10));
  EXPECT_DOUBLE_EQ(s.lr_at(25), per_iteration.lr_at(20));
}

TEST(CosineSchedule, WarmupRampsLinearly) {
  CosineScheduleParams p = params(100);
  p.warmup_steps = 4;
  const CosineSchedule s(p);
  const CosineSchedule plain(params(100));
  EXPECT_DOUBLE_EQ(s.lr_at(0), plain.lr_at(0) * 0.25);
  EXPECT_DOUBLE_EQ(s.lr_at(3), plain.lr_at(3));
  EXPECT_DOUBLE_EQ(s.lr_at(4), plain.lr_at(4));
}

TEST(CosineSchedule, RejectsBadParameters) {
  CosineScheduleParams p = params(0);
  EXPECT_THROW(CosineSchedule{p}, UsageError);
  p = params(10, 0);
  EXPECT_THROW(CosineSchedule{p}, UsageError);
  p = params(10);
  p.eta_min_ratio = 1.5;
  EXPECT_THROW(CosineSchedule{p}, UsageError);
  p = params(10);
  p.base_lr = std::nan("");
  EXPECT_THROW(CosineSchedule{p}, UsageError);
  p = params(10);
  p.warmup_steps = -1;
  EXPECT_THROW(CosineSchedule{p}, UsageError);
  EXPECT_THROW(parse_schedule_stepping("per_batch"), UsageError);
  EXPECT_EQ(parse_schedule_stepping("per_epoch"), ScheduleStepping::per_epoch);
  EXPECT_EQ(to_string(ScheduleStepping::per_iteration), "per_iteration");
}

}  // namespace
}  // namespace psa::trainer::train
