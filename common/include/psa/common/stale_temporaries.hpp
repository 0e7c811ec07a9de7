#pragma once
// Leftovers of killed writers. AtomicFile names its temporary "<target><marker><pid>.<n>"; a process killed
// between creating and renaming it leaves that file behind forever, since a re-run only writes the targets it
// still needs. Writers remove the temporaries whose writing process no longer exists on this host, so a resumed
// batch or training run ends with a clean folder.
#include <filesystem>

namespace psa {

// Removes "<target>*" atomic temporaries beside `target` whose pid is not a live process. Never throws:
// a temporary that cannot be parsed or removed is left alone (it might belong to a live writer).
void remove_stale_temporaries(const std::filesystem::path& target) noexcept;

// The same for every atomic temporary directly inside `dir` (a run folder after a killed trainer). Returns how
// many were removed.
std::size_t remove_stale_temporaries_in(const std::filesystem::path& dir) noexcept;

}  // namespace psa
