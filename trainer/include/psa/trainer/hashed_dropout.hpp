#pragma once
// Dropout on a feature matrix whose mask comes from a counter-based hash of (seed, element index) instead of
// torch's sequential Mersenne Twister: on the CPU it runs on every intra-op thread (torch 1.13's bernoulli_
// draws serially, about 80 ms for the 7 M features of one pretraining view), and the backward recomputes the
// mask from the seed instead of keeping it. The seed is drawn from torch's default CPU generator, so
// at::manual_seed still fixes every mask; the mask does not depend on the thread count.
#include <ATen/core/Tensor.h>

namespace psa::trainer {

// Training: each element is zeroed with probability p, the rest scaled by 1 / (1 - p); otherwise (or p == 0)
// the input itself. Differentiable in x. Non-CPU tensors use at::dropout. psa::UsageError for p outside [0, 1].
at::Tensor hashed_dropout(const at::Tensor& x, double p, bool training);

}  // namespace psa::trainer
