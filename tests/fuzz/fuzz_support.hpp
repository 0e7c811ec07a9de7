#pragma once
// Helpers shared by the fuzz targets: the target registry of the replay build, a scratch file for readers
// that only take a path, and the "psa::Error is fine, anything else is a bug" rule.
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <string_view>

namespace psa::fuzz {

using TargetBody = void (*)(std::string_view input);

// Replay build only: remembers `body` under `name`; returns true so it can initialise a static.
bool register_target(const std::string& name, TargetBody body);
// Every registered target, by name.
const std::map<std::string, TargetBody>& registered_targets();

// A private scratch directory for this process (created once, removed at exit); readers that take a path
// get the input through a file in it.
const std::filesystem::path& scratch_dir();
// Writes `bytes` to scratch_dir()/name (overwriting) and returns the path.
std::filesystem::path write_scratch(const std::string& name, std::string_view bytes);

// Runs `parse`; swallows psa::Error (the documented rejection of bad input) and lets everything else escape,
// which aborts the fuzzer with the exception's message (libFuzzer reports it as a crash) or fails the replay test.
void expect_clean_rejection(const std::function<void()>& parse);

}  // namespace psa::fuzz
