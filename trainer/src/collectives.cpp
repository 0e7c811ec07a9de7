#include "psa/trainer/collectives.hpp"

namespace psa::trainer {

const Collectives& local_collectives() {
  static const Collectives identity;
  return identity;
}

}  // namespace psa::trainer
