#include "psa/data/frame_reader_registry.hpp"

#include <map>
#include <mutex>

namespace psa::data {
namespace {

struct Registry {
  std::mutex mutex;
  std::map<FrameFormat, FrameFileReader> readers;
};

// Function-local so registrations from other libraries' static initialisers never see it unconstructed.
Registry& registry() {
  static Registry r;
  return r;
}

}  // namespace

void register_frame_reader(FrameFormat format, FrameFileReader reader) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  r.readers[format] = std::move(reader);
}

FrameFileReader registered_frame_reader(FrameFormat format) {
  Registry& r = registry();
  std::lock_guard lock(r.mutex);
  const auto it = r.readers.find(format);
  return it == r.readers.end() ? FrameFileReader{} : it->second;
}

}  // namespace psa::data
