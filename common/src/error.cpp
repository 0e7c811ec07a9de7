#include "psa/common/error.hpp"

namespace psa {

Error::Error(const std::string& message, ErrorContext ctx)
    : std::runtime_error(format(message, ctx)), message_(message), ctx_(std::move(ctx)) {}

std::string Error::format(const std::string& message, const ErrorContext& ctx) {
  std::string out;
  out.reserve(ctx.file.size() + ctx.frame.size() + message.size() + 16);
  out.append(ctx.file);
  if (!ctx.frame.empty()) {
    out.append(ctx.file.empty() ? "frame " : " (frame ");
    out.append(ctx.frame);
    if (!ctx.file.empty()) out.push_back(')');
  }
  if (!out.empty()) out.append(": ");
  out.append(message);
  return out;
}

Error Error::with_context(const ErrorContext& outer) const {
  ErrorContext merged = ctx_;
  if (merged.file.empty()) merged.file = outer.file;
  if (merged.frame.empty()) merged.frame = outer.frame;
  return Error(message_, merged);
}

}  // namespace psa
