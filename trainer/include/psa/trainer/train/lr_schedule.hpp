#pragma once
// Cosine learning-rate annealing as a pure function of the step counter, so resuming a run restores the schedule
// from the step alone (no scheduler object state to lose) and pretraining and fine-tuning share one formula:
//   lr(t) = base_lr * (eta_min_ratio + (1 - eta_min_ratio) * (1 + cos(pi * t / T)) / 2)
// As the reference: pretraining eta_min_ratio 1e-3 (eta_min = lr/1000), T = iters_per_epoch * epochs; fine-tuning
// eta_min_ratio 1e-5, which is exactly (1 - 1e-5) * cosine + 1e-5.
#include <cstdint>
#include <string>

namespace psa::trainer::train {

enum class ScheduleStepping {
  per_iteration,  // t = the step: lr changes every iteration (our default for both stages)
  per_epoch,      // t = epoch * iters_per_epoch: the reference pretraining script's stepping (lr constant within an epoch)
};

// Parses "per_iteration" / "per_epoch"; throws psa::UsageError listing both.
ScheduleStepping parse_schedule_stepping(const std::string& name);
std::string to_string(ScheduleStepping stepping);

struct CosineScheduleParams {
  double base_lr = 0.12;                                      // peak learning rate (reference pretraining: 0.12)
  double eta_min_ratio = 1e-3;                                // final lr / base_lr (reference pretraining: eta_min = lr/1000)
  std::int64_t total_steps = 1;                               // T: optimiser steps of the whole run
  std::int64_t steps_per_epoch = 1;                           // iterations per epoch, for per_epoch stepping
  std::int64_t warmup_steps = 0;                              // linear ramp from 0 over this many steps (0 = none, as the reference)
  ScheduleStepping stepping = ScheduleStepping::per_iteration;  // when the cosine advances

  // Throws psa::UsageError naming the field for non-positive counts, a negative or non-finite lr, or a ratio
  // outside [0, 1].
  void validate() const;
};

class CosineSchedule {
 public:
  explicit CosineSchedule(CosineScheduleParams params);
  // The learning rate for optimiser step `step` (0-based); steps past total_steps stay at the minimum.
  double lr_at(std::int64_t step) const;
  const CosineScheduleParams& params() const { return params_; }

 private:
  CosineScheduleParams params_;
};

}  // namespace psa::trainer::train
