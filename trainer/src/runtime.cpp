#include "psa/trainer/runtime.hpp"

#include <ATen/Parallel.h>

#include "psa/common/cli.hpp"

namespace psa::trainer {

void set_compute_threads(int threads) { at::set_num_threads(threads > 0 ? threads : cli::available_cpus()); }

int compute_threads() { return at::get_num_threads(); }

}  // namespace psa::trainer
