#include "psa/data/json_lines.hpp"

#include <string>

#include "psa/common/atomic_file.hpp"
#include "psa/common/error.hpp"

namespace psa::data {

std::vector<nlohmann::json> read_json_lines(const std::filesystem::path& file) {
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

}  // namespace psa::data
