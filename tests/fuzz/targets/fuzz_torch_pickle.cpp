// The pickle stream of torch.save files (data.pkl), as the trainer reads Python checkpoints.
#include "fuzz_target.hpp"
#include "psa/data/torch_pickle.hpp"

PSA_FUZZ_TARGET(torch_pickle) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto doc = psa::data::pickle::parse_torch_pickle(input);
    // Every tensor that parses fits its storage.
    const auto& root = doc.root();
    for (const auto& [key, value] : root.entries) {
      if (value->kind != psa::data::pickle::Value::Kind::tensor) continue;
      const auto& t = value->tensor;
      std::int64_t last = t.offset;
      bool empty = false;
      for (std::size_t d = 0; d < t.size.size(); ++d) {
        if (t.size[d] == 0) empty = true;
        else last += (t.size[d] - 1) * t.stride[d];
      }
      if (!empty && last >= t.storage_numel) std::abort();
      if (psa::data::pickle::dtype_size(t.dtype) == 0) std::abort();
    }
  });
}
