#include "psa/trainer/runtime.hpp"

#include <ATen/Parallel.h>

#include "psa/common/cli.hpp"
#include "psa/common/memory.hpp"

namespace psa::trainer {

bool keep_freed_memory_for_reuse() { return psa::keep_freed_memory_for_reuse(); }

void set_compute_threads(int threads) { at::set_num_threads(threads > 0 ? threads : cli::available_cpus()); }

int compute_threads() { return at::get_num_threads(); }

}  // namespace psa::trainer
