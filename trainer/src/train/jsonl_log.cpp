#include "psa/trainer/train/jsonl_log.hpp"

#include <cerrno>
#include <cstring>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"
#include "psa/data/json_lines.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {

std::vector<nlohmann::json> JsonlLog::read(const fs::path& file) { return data::read_json_lines(file); }

JsonlLog::JsonlLog(fs::path file, std::optional<std::int64_t> keep_through_step) : file_(std::move(file)) {
  std::error_code ec;
  if (keep_through_step && fs::exists(file_, ec)) {
    std::string kept;
    for (const auto& record : read(file_)) {
      const auto step = record.find("step");
      if (step != record.end() && step->is_number_integer() && step->get<std::int64_t>() > *keep_through_step) break;
      kept += record.dump() + "\n";
    }
    write_file_atomic(file_, kept);
  } else {
    write_file_atomic(file_, std::string_view{});
  }
  out_ = std::fopen(file_.c_str(), "ab");
  if (!out_) throw Error(std::string("cannot open the log for appending: ") + std::strerror(errno), {file_.string(), ""});
}

JsonlLog::~JsonlLog() {
  if (out_) std::fclose(out_);
}

void JsonlLog::append(const nlohmann::json& record) {
  const std::string line = record.dump() + "\n";
  if (std::fwrite(line.data(), 1, line.size(), out_) != line.size() || std::fflush(out_) != 0)
    throw Error(std::string("cannot append to the log: ") + std::strerror(errno), {file_.string(), ""});
}

}  // namespace psa::trainer::train
