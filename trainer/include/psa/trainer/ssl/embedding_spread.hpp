#pragma once
// How spread out a set of embeddings is, the two numbers that tell a contrastive run's collapse from its
// progress: a MoCo queue whose keys crowd into a few directions gives every query hard negatives (the InfoNCE
// loss rises although the positives stay close), and a rank far below the embedding width is dimensional collapse.
#include <ATen/core/Tensor.h>

#include <cstdint>

namespace psa::trainer {

struct EmbeddingSpread {
  std::int64_t rows = 0;       // embeddings measured
  double mean_cosine = 0;      // mean cosine over all pairs of distinct rows (rows L2-normalised first); 0 for < 2 rows
  double effective_rank = 0;   // exp(entropy of the normalised singular values) of the centred unit rows, in [1, dim]
                               // (Roy and Vetterli 2007); 0 for < 2 rows
};

// Spread of rows [N, D] (any device, float or double). Zero rows count as rows but add nothing to the cosines.
// Throws psa::Error for a tensor that is not a matrix or holds a non-finite value.
EmbeddingSpread embedding_spread(const at::Tensor& rows);

}  // namespace psa::trainer
