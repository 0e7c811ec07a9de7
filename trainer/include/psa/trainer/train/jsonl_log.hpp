#pragma once
// An append-only JSON-lines log: one object per line, flushed as it is written, so a killed run loses at most
// the line being written. A resumed run first cuts the log back to the step of the checkpoint it restarts from,
// so the log never holds a step twice and reads as if the run had never stopped.
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

namespace psa::trainer::train {

class JsonlLog {
 public:
  // Opens `file` for appending. Without `keep_through_step` the file starts empty. With it, the existing lines
  // are kept up to and including the last whose "step" is <= keep_through_step; later lines and a torn last line
  // are dropped (atomic rewrite) before appending. Throws psa::Error naming the file.
  JsonlLog(std::filesystem::path file, std::optional<std::int64_t> keep_through_step);
  ~JsonlLog();
  JsonlLog(const JsonlLog&) = delete;
  JsonlLog& operator=(const JsonlLog&) = delete;

  // Writes one line and flushes it to the kernel.
  void append(const nlohmann::json& record);
  const std::filesystem::path& file() const { return file_; }

  // Every complete line of `file`; a torn (unterminated, unparsable) last line is skipped. A malformed line in the
  // middle throws psa::Error with its line number.
  static std::vector<nlohmann::json> read(const std::filesystem::path& file);

 private:
  std::filesystem::path file_;
  std::FILE* out_ = nullptr;
};

}  // namespace psa::trainer::train
