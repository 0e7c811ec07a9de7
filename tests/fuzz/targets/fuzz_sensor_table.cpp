// The sensor table (data/sensors/sensors.yaml layout) and the geometry queries on every sensor it accepts.
#include <cmath>

#include "fuzz_target.hpp"
#include "psa/data/sensor_model.hpp"

PSA_FUZZ_TARGET(sensor_table) {
  psa::fuzz::expect_clean_rejection([&] {
    const auto table = psa::data::parse_sensor_table(input, "fuzz.yaml");
    for (const auto& s : table) {
      if (s.channels <= 0 || s.columns <= 0 || static_cast<int>(s.elevations_deg.size()) != s.channels) std::abort();
      for (int r = 0; r < s.channels; ++r) (void)s.self_occluded(r, s.azimuth_rad(r % s.columns));
      const int c = s.column_of(0.1);
      if (c < 0 || c >= s.columns) std::abort();
      const int ring = s.ring_of(s.elevation_rad(s.channels - 1));
      if (ring != s.channels - 1) std::abort();
    }
  });
}
