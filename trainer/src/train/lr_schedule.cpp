#include "psa/trainer/train/lr_schedule.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "psa/common/error.hpp"

namespace psa::trainer::train {

ScheduleStepping parse_schedule_stepping(const std::string& name) {
  if (name == "per_iteration") return ScheduleStepping::per_iteration;
  if (name == "per_epoch") return ScheduleStepping::per_epoch;
  throw UsageError("schedule stepping '" + name + "' is not one of: per_iteration, per_epoch");
}

std::string to_string(ScheduleStepping stepping) {
  return stepping == ScheduleStepping::per_epoch ? "per_epoch" : "per_iteration";
}

void CosineScheduleParams::validate() const {
  if (!std::isfinite(base_lr) || base_lr < 0) throw UsageError("base_lr is " + std::to_string(base_lr) + ", expected a finite value >= 0");
  if (!(eta_min_ratio >= 0 && eta_min_ratio <= 1))
    throw UsageError("eta_min_ratio is " + std::to_string(eta_min_ratio) + ", expected a value in [0, 1]");
  if (total_steps < 1) throw UsageError("total_steps is " + std::to_string(total_steps) + ", expected >= 1");
  if (steps_per_epoch < 1) throw UsageError("steps_per_epoch is " + std::to_string(steps_per_epoch) + ", expected >= 1");
  if (warmup_steps < 0) throw UsageError("warmup_steps is " + std::to_string(warmup_steps) + ", expected >= 0");
}

CosineSchedule::CosineSchedule(CosineScheduleParams params) : params_(params) { params_.validate(); }

double CosineSchedule::lr_at(std::int64_t step) const {
  step = std::max<std::int64_t>(step, 0);
  std::int64_t t = step;
  if (params_.stepping == ScheduleStepping::per_epoch) t = step / params_.steps_per_epoch * params_.steps_per_epoch;
  t = std::min(t, params_.total_steps);
  const double progress = static_cast<double>(t) / static_cast<double>(params_.total_steps);
  const double cosine = 0.5 * (1.0 + std::cos(std::numbers::pi * progress));
  double lr = params_.base_lr * (params_.eta_min_ratio + (1.0 - params_.eta_min_ratio) * cosine);
  if (step < params_.warmup_steps) lr *= static_cast<double>(step + 1) / static_cast<double>(params_.warmup_steps);
  return lr;
}

}  // namespace psa::trainer::train
