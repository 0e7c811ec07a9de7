#include "header_checks.hpp"

#include <cctype>
#include <cstdint>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::data::detail {
namespace {

constexpr std::size_t kMaxHeaderBytes = 1 << 20;  // far above any real header; bounds the scan of a junk file

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& why) {
  throw Error(why, {path.string(), ""});
}

std::vector<std::string> split(const std::string& line) {
  std::istringstream in(line);
  std::vector<std::string> out;
  for (std::string t; in >> t;) out.push_back(t);
  return out;
}

// Words separated by runs of spaces and tabs only (how PCL's PLY reader splits obj_info lines).
std::vector<std::string> split_at_spaces_and_tabs(const std::string& line) {
  std::vector<std::string> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) out.push_back(line.substr(start, i - start));
  }
  return out;
}

std::optional<std::uint64_t> parse_count(const std::string& s) {
  if (s.empty() || s.size() > 19) return std::nullopt;
  std::uint64_t v = 0;
  for (char c : s) {
    if (c < '0' || c > '9') return std::nullopt;
    v = v * 10 + static_cast<std::uint64_t>(c - '0');
  }
  return v;
}

std::uint64_t count_or_fail(const std::filesystem::path& path, const std::string& s, const std::string& what) {
  const auto v = parse_count(s);
  if (!v) fail(path, what + " '" + s + "' is not a non-negative integer");
  return *v;
}

// a * b, or nullopt on overflow.
std::optional<std::uint64_t> times(std::uint64_t a, std::uint64_t b) {
  if (a != 0 && b > std::numeric_limits<std::uint64_t>::max() / a) return std::nullopt;
  return a * b;
}

// Reads header lines up to and including the one starting with `last_keyword`; returns them and the byte
// offset just after that line.
struct HeaderLines {
  std::vector<std::string> lines;         // without a trailing '\r'
  std::vector<bool> raw_empty;            // the line had no byte at all before the '\r' was taken off
  std::uint64_t body_offset = 0;
  std::uint64_t file_size = 0;
};

HeaderLines read_header(const std::filesystem::path& path, const std::string& last_keyword, const char* format) {
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) fail(path, "file does not exist");
  if (std::filesystem::is_directory(status)) fail(path, "is a directory, expected a file");
  HeaderLines h;
  h.file_size = std::filesystem::file_size(path, ec);
  std::ifstream in(path, std::ios::binary);
  if (!in || ec) fail(path, "cannot open for reading");
  std::string line;
  while (std::getline(in, line)) {
    h.body_offset += line.size() + 1;
    if (h.body_offset > kMaxHeaderBytes) break;
    h.raw_empty.push_back(line.empty());
    if (!line.empty() && line.back() == '\r') line.pop_back();
    h.lines.push_back(line);
    const auto words = split(line);
    if (!words.empty() && words[0] == last_keyword) {
      h.body_offset = std::min(h.body_offset, h.file_size);
      return h;
    }
  }
  fail(path, std::string("not a ") + format + " file: no '" + last_keyword + "' line ends the header");
}

// The PCD header keywords besides VERSION (which PCL reads and ignores).
constexpr const char* kPcdKeywords[] = {"FIELDS", "COLUMNS", "SIZE",      "TYPE",   "COUNT",
                                        "WIDTH",  "HEIGHT",  "VIEWPOINT", "POINTS", "DATA"};

// PCL's PCD header loop does not stop at DATA: it goes on reading lines, skipping empty and '#' lines and taking
// any line whose first word *starts with* a keyword as more header. Binary data that begins like "COLUMNS..."
// thus redefines the fields after the sizes were read, and PCL then reads with garbage sizes (found by fuzzing:
// a 0x2020202020202020-byte allocation). Such a file is refused here, since no PCD writer produces it.
void check_nothing_after_data_reads_as_header(const std::filesystem::path& path, std::uint64_t body_offset) {
  std::ifstream in(path, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(body_offset));
  std::string line;
  std::uint64_t scanned = 0;
  while (scanned < kMaxHeaderBytes && std::getline(in, line)) {
    scanned += line.size() + 1;
    if (line.empty()) continue;
    const auto words = split(line);
    if (words.empty()) return;  // PCL stops at a line of blanks
    const std::string& first = words[0];
    if (first[0] == '#' || first.rfind("VERSION", 0) == 0) continue;  // skipped by PCL, which reads on
    for (const char* keyword : kPcdKeywords)
      if (first.rfind(keyword, 0) == 0)
        fail(path, "corrupt PCD: the data after the DATA line starts with '" + std::string(keyword) +
                       "', which PCL would read as another header line");
    return;
  }
}

}  // namespace

void check_pcd_header(const std::filesystem::path& path) {
  const HeaderLines h = read_header(path, "DATA", "PCD");
  std::map<std::string, std::vector<std::string>> entries;
  for (std::size_t i = 0; i < h.lines.size(); ++i) {
    const std::string& line = h.lines[i];
    auto words = split(line);
    // PCL skips empty lines but ends its header at a line of blanks (a lone '\r' or '\v' included) and then reads
    // fields it never got (a null dereference; found by fuzzing).
    if (words.empty() && !h.raw_empty[i])
      fail(path, "PCD header line " + std::to_string(i + 1) + " holds only blanks (PCL would end the header there)");
    if (words.empty() || words[0][0] == '#') continue;
    bool known = words[0] == "VERSION";
    for (const char* k : kPcdKeywords) known = known || words[0] == k;
    if (!known) fail(path, "not a PCD file: unexpected header line '" + line + "'");
    const std::string key = words[0] == "COLUMNS" ? "FIELDS" : words[0];
    // PCL acts on each line as it comes (POINTS sizes its buffer by the SIZE/COUNT seen so far), so a repeated
    // keyword makes it use values this check never compared (found by fuzzing: a 46-petabyte allocation).
    if (entries.count(key))
      fail(path, "PCD header repeats " + key + " (line " + std::to_string(i + 1) + ")");
    words.erase(words.begin());
    entries[key] = std::move(words);
  }
  const auto need = [&](const char* key) -> const std::vector<std::string>& {
    const auto it = entries.find(key);
    if (it == entries.end() || it->second.empty()) fail(path, std::string("PCD header lacks ") + key);
    return it->second;
  };
  const auto& fields = need("FIELDS");
  const auto& sizes = need("SIZE");
  const auto& types = need("TYPE");
  const std::vector<std::string> ones(fields.size(), "1");
  const auto& counts = entries.count("COUNT") ? entries["COUNT"] : ones;
  if (sizes.size() != fields.size() || types.size() != fields.size() || counts.size() != fields.size())
    fail(path, "PCD header has " + std::to_string(fields.size()) + " FIELDS but " + std::to_string(sizes.size()) +
                   " SIZE, " + std::to_string(types.size()) + " TYPE and " + std::to_string(counts.size()) +
                   " COUNT entries");
  std::uint64_t point_step = 0, values_per_point = 0;
  for (std::size_t i = 0; i < fields.size(); ++i) {
    const std::uint64_t size = count_or_fail(path, sizes[i], "SIZE");
    const std::uint64_t count = count_or_fail(path, counts[i], "COUNT");
    const std::string& type = types[i];
    const bool ok = (type == "F" && (size == 4 || size == 8)) ||
                    ((type == "I" || type == "U") && (size == 1 || size == 2 || size == 4 || size == 8));
    if (!ok || count == 0 || count > 1'000'000)
      fail(path, "PCD field '" + fields[i] + "' has an unsupported TYPE " + type + " / SIZE " + sizes[i] + " / COUNT " +
                     counts[i]);
    point_step += size * count;
    values_per_point += count;
  }
  const std::uint64_t width = count_or_fail(path, need("WIDTH")[0], "WIDTH");
  const std::uint64_t height = entries.count("HEIGHT") ? count_or_fail(path, need("HEIGHT")[0], "HEIGHT") : 1;
  const auto area = times(width, height);
  if (!area) fail(path, "PCD WIDTH x HEIGHT overflows");
  const std::uint64_t points = entries.count("POINTS") ? count_or_fail(path, need("POINTS")[0], "POINTS") : *area;
  if (points != *area)
    fail(path, "PCD header says POINTS " + std::to_string(points) + " but WIDTH x HEIGHT = " + std::to_string(*area));
  check_nothing_after_data_reads_as_header(path, h.body_offset);
  const std::string& data = need("DATA")[0];
  const std::uint64_t body = h.file_size - h.body_offset;
  const auto bytes = times(points, point_step);
  if (!bytes) fail(path, "PCD point count overflows");
  if (data == "binary") {
    if (body < *bytes)
      fail(path, "truncated PCD: " + std::to_string(body) + " data bytes, " + std::to_string(points) + " points of " +
                     std::to_string(point_step) + " bytes need " + std::to_string(*bytes));
  } else if (data == "binary_compressed") {
    // Zero points too: PCL still reads the block header and allocates the size it claims (found by fuzzing).
    if (body < 8) fail(path, "truncated PCD: the compressed block header is missing");
    std::ifstream in(path, std::ios::binary);
    in.seekg(static_cast<std::streamoff>(h.body_offset));
    unsigned char sizes_raw[8];
    in.read(reinterpret_cast<char*>(sizes_raw), 8);
    const auto u32 = [&](int at) {
      return static_cast<std::uint64_t>(sizes_raw[at]) | static_cast<std::uint64_t>(sizes_raw[at + 1]) << 8 |
             static_cast<std::uint64_t>(sizes_raw[at + 2]) << 16 | static_cast<std::uint64_t>(sizes_raw[at + 3]) << 24;
    };
    const std::uint64_t compressed = u32(0), uncompressed = u32(4);
    if (compressed > body - 8)
      fail(path, "truncated PCD: compressed block of " + std::to_string(compressed) + " bytes, " +
                     std::to_string(body - 8) + " present");
    if (uncompressed != *bytes)
      fail(path, "corrupt PCD: compressed block unpacks to " + std::to_string(uncompressed) + " bytes, " +
                     std::to_string(points) + " points need " + std::to_string(*bytes));
  } else if (data == "ascii") {
    // Every value takes at least one character and one separator.
    const auto min_text = times(points, values_per_point * 2);
    if (!min_text || *min_text > body + 1)
      fail(path, "truncated PCD: " + std::to_string(body) + " bytes of text cannot hold " + std::to_string(points) +
                     " points");
  } else {
    fail(path, "unsupported PCD DATA '" + data + "' (ascii, binary or binary_compressed)");
  }
}

void check_ply_header(const std::filesystem::path& path) {
  const HeaderLines h = read_header(path, "end_header", "PLY");
  if (h.lines.empty() || h.lines[0] != "ply") fail(path, "not a PLY file: it does not start with 'ply'");
  static const std::map<std::string, std::uint64_t> kTypeSize = {
      {"char", 1},  {"uchar", 1},   {"int8", 1},   {"uint8", 1},  {"short", 2}, {"ushort", 2},
      {"int16", 2}, {"uint16", 2},  {"int", 4},    {"uint", 4},   {"int32", 4}, {"uint32", 4},
      {"float", 4}, {"float32", 4}, {"double", 8}, {"float64", 8}};
  std::string format;
  std::uint64_t min_binary = 0, min_values = 0;
  std::uint64_t element_count = 0, element_min_size = 0, element_values = 0;
  bool in_element = false;
  // PCL's PLYReader sizes its buffer by the cloud's width x height, not by the vertex count, and a mismatch makes
  // it write past the buffer (an assert abort in Debian's build). "obj_info num_cols/num_rows" set width/height
  // whenever they come; "element vertex N" sets N x 1 only if one of them is still 0. Both found by fuzzing
  // (tests/fuzz/regressions/ply/): both obj_info values before the vertex element, and a single num_cols after it.
  // PCL splits obj_info lines at spaces and tabs only, so the same split decides what it sees.
  std::uint64_t pcl_width = 0, pcl_height = 0, vertex_count = 0;
  int vertex_elements = 0;
  const auto close_element = [&] {
    if (!in_element) return;
    const auto b = times(element_count, element_min_size), v = times(element_count, element_values);
    if (!b || !v) fail(path, "PLY element count overflows");
    min_binary += *b;
    min_values += *v;
  };
  for (std::size_t i = 1; i < h.lines.size(); ++i) {
    // PCL finds keywords after skipping blanks but then splits obj_info lines at every blank and asserts that
    // the first piece is "obj_info": a leading blank aborts the process (found by fuzzing).
    if (!h.lines[i].empty() && std::isspace(static_cast<unsigned char>(h.lines[i][0])))
      fail(path, "PLY header line " + std::to_string(i + 1) + " starts with a blank");
    const auto w = split(h.lines[i]);
    if (!w.empty() && w[0] == "obj_info") {
      const auto pcl_words = split_at_spaces_and_tabs(h.lines[i]);
      if (pcl_words.size() >= 3 && (pcl_words[1] == "num_cols" || pcl_words[1] == "num_rows")) {
        if (pcl_words.size() != 3) fail(path, "bad PLY obj_info line '" + h.lines[i] + "'");
        const std::uint64_t v = count_or_fail(path, pcl_words[2], "PLY obj_info " + pcl_words[1]);
        if (v > 0xFFFFFFFFu) fail(path, "PLY obj_info " + pcl_words[1] + " " + pcl_words[2] + " is too large");
        (pcl_words[1] == "num_cols" ? pcl_width : pcl_height) = v;
      }
      continue;
    }
    if (w.empty() || w[0] == "comment" || w[0] == "obj_info" || w[0] == "end_header") continue;
    if (w[0] == "format") {
      if (w.size() != 3 || (w[1] != "ascii" && w[1] != "binary_little_endian" && w[1] != "binary_big_endian"))
        fail(path, "bad PLY format line '" + h.lines[i] + "'");
      format = w[1];
    } else if (w[0] == "element") {
      if (w.size() != 3) fail(path, "bad PLY element line '" + h.lines[i] + "'");
      close_element();
      in_element = true;
      element_count = count_or_fail(path, w[2], "PLY element count");
      element_min_size = element_values = 0;
      if (w[1] == "vertex") {
        if (++vertex_elements > 1) fail(path, "PLY header declares more than one vertex element");
        vertex_count = element_count;
        if (pcl_width == 0 || pcl_height == 0) {
          pcl_width = element_count;
          pcl_height = 1;
        }
      }
    } else if (w[0] == "property") {
      if (!in_element) fail(path, "PLY property before any element: '" + h.lines[i] + "'");
      const bool list = w.size() == 5 && w[1] == "list";
      if (!(list || w.size() == 3)) fail(path, "bad PLY property line '" + h.lines[i] + "'");
      const auto type = kTypeSize.find(w[1 + (list ? 1 : 0)]);
      if (type == kTypeSize.end() || (list && !kTypeSize.count(w[3])))
        fail(path, "unknown PLY property type in '" + h.lines[i] + "'");
      element_min_size += type->second;  // a list costs at least its count
      element_values += 1;
    } else {
      fail(path, "unexpected PLY header line '" + h.lines[i] + "'");
    }
  }
  close_element();
  if (format.empty()) fail(path, "PLY header lacks a format line");
  if (vertex_elements > 0 && pcl_width * pcl_height != vertex_count)
    fail(path, "PLY obj_info gives " + std::to_string(pcl_width) + " x " + std::to_string(pcl_height) +
                   " points (num_cols x num_rows), the vertex element has " + std::to_string(vertex_count));
  const std::uint64_t body = h.file_size - h.body_offset;
  if (format == "ascii") {
    const auto min_text = times(min_values, 2);
    if (!min_text || *min_text > body + 1)
      fail(path, "truncated PLY: " + std::to_string(body) + " bytes of text cannot hold the declared elements");
  } else if (body < min_binary) {
    fail(path, "truncated PLY: " + std::to_string(body) + " data bytes, the declared elements need at least " +
                   std::to_string(min_binary));
  }
}

}  // namespace psa::data::detail
