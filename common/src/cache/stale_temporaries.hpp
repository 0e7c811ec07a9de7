#pragma once
// Leftovers of killed writers. AtomicFile names its temporary "<target><marker><pid>.<n>"; a process killed
// between creating and renaming it leaves that file behind forever, since a re-run only writes the targets it
// still needs. Before writing a cache, its writer removes the temporaries of the same target whose writing
// process no longer exists on this host, so a resumed batch ends with a clean folder.
#include <filesystem>

namespace psa::cache::detail {

// Removes "<target>*" atomic temporaries beside `target` whose pid is not a live process. Never throws:
// a temporary that cannot be parsed or removed is left alone (it might belong to a live writer).
void remove_stale_temporaries(const std::filesystem::path& target) noexcept;

}  // namespace psa::cache::detail
