#include "psa/common/cache/freshness.hpp"

#include <system_error>

#include "psa/common/error.hpp"

namespace psa::cache {
namespace {

std::string identity_text(const FileIdentity& id) {
  return std::to_string(id.size) + " bytes, hash " + to_hex(id.hash);
}

std::string source_change(const FileIdentity& stored, const FileIdentity& now, const std::filesystem::path& source) {
  return "stale: source frame changed (cache made from " + identity_text(stored) + "; " + source.string() +
         " now has " + identity_text(now) + ")";
}

Freshness not_up_to_date(std::string reason) { return Freshness{false, std::move(reason)}; }

}  // namespace

void verify_source(const CacheHeader& header, const FileIdentity& source, const std::filesystem::path& source_path,
                   const std::filesystem::path& cache_path) {
  if (header.provenance.source != source)
    throw Error(source_change(header.provenance.source, source, source_path), {cache_path.string(), ""});
}

void verify_source(const CacheHeader& header, const std::filesystem::path& source_path,
                   const std::filesystem::path& cache_path) {
  verify_source(header, file_identity(source_path), source_path, cache_path);
}

void verify_source(const std::filesystem::path& cache_path, const std::filesystem::path& source_path) {
  verify_source(read_cache_header(cache_path), source_path, cache_path);
}

void check_point_count(const CacheHeader& header, std::uint64_t frame_points, const std::filesystem::path& cache_path) {
  if (header.point_count != frame_points)
    throw Error("point count " + std::to_string(header.point_count) + " does not match source frame's " +
                    std::to_string(frame_points),
                {cache_path.string(), ""});
}

Freshness is_up_to_date(const std::filesystem::path& cache_path, const FileIdentity& source,
                        std::uint64_t params_hash, std::optional<std::uint64_t> dependency_hash) noexcept {
  try {
    std::error_code ec;
    if (!std::filesystem::exists(cache_path, ec)) return not_up_to_date("missing: no cache at " + cache_path.string());
    CacheHeader header;
    try {
      header = read_cache_header(cache_path);
    } catch (const std::exception& e) {
      return not_up_to_date(std::string("unreadable: ") + e.what());
    }
    const Provenance& p = header.provenance;
    if (p.source != source)
      return not_up_to_date("stale: source frame changed (cache made from " + identity_text(p.source) +
                            ", frame now has " + identity_text(source) + ")");
    if (p.params_hash != params_hash)
      return not_up_to_date("stale: parameters changed (cache made with params hash " + to_hex(p.params_hash) +
                            ", current " + to_hex(params_hash) + ")");
    if (dependency_hash) {
      if (!p.dependency_hash)
        return not_up_to_date("stale: cache records no upstream cache, expected " + to_hex(*dependency_hash));
      if (*p.dependency_hash != *dependency_hash)
        return not_up_to_date("stale: made from a different upstream cache (recorded " + to_hex(*p.dependency_hash) +
                              ", current " + to_hex(*dependency_hash) + ")");
    }
    return Freshness{true, {}};
  } catch (...) {
    // Only allocation failures can get here; "redo the frame" is the safe answer.
    return Freshness{false, "unreadable: unexpected error while checking"};
  }
}

Freshness is_up_to_date(const std::filesystem::path& cache_path, const std::filesystem::path& source_path,
                        std::uint64_t params_hash, std::optional<std::uint64_t> dependency_hash) noexcept {
  try {
    FileIdentity source;
    try {
      source = file_identity(source_path);
    } catch (const std::exception& e) {
      return not_up_to_date(std::string("source unreadable: ") + e.what());
    }
    return is_up_to_date(cache_path, source, params_hash, dependency_hash);
  } catch (...) {
    return Freshness{false, "unreadable: unexpected error while checking"};
  }
}

}  // namespace psa::cache
