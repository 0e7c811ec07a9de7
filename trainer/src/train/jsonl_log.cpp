#include "psa/trainer/train/jsonl_log.hpp"

#include <cerrno>
#include <cstring>
#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace fs = std::filesystem;

namespace psa::trainer::train {

std::vector<nlohmann::json> JsonlLog::read(const fs::path& file) {
  const std::string text = read_file(file);
  std::vector<nlohmann::json> out;
  std::size_t begin = 0, line_number = 0;
  while (begin < text.size()) {
    ++line_number;
    const std::size_t end = text.find('\n', begin);
    const bool terminated = end != std::string::npos;
    const std::string line = text.substr(begin, terminated ? end - begin : std::string::npos);
    begin = terminated ? end + 1 : text.size();
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      out.push_back(nlohmann::json::parse(line));
    } catch (const nlohmann::json::exception& e) {
      if (!terminated) break;  // the line a killed writer was in the middle of
      throw Error("log line " + std::to_string(line_number) + " is not JSON: " + std::string(e.what()).substr(0, 120),
                  {file.string(), ""});
    }
  }
  return out;
}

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
