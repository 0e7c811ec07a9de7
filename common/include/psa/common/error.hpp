#pragma once
// Errors that carry where they happened (file, frame), so a batch run can report
// "velodyne/000123.bin (frame 00/000123): file size 1001 is not a multiple of 16".
#include <stdexcept>
#include <string>

namespace psa {

struct ErrorContext {
  std::string file;   // path of the offending file, empty if none
  std::string frame;  // stable frame id (e.g. "00/000123"), empty if unknown
};

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message, ErrorContext ctx = {});
  const std::string& message() const { return message_; }
  const ErrorContext& context() const { return ctx_; }
  // Returns a copy with missing context fields filled in from `outer`.
  Error with_context(const ErrorContext& outer) const;

 private:
  static std::string format(const std::string& message, const ErrorContext& ctx);
  std::string message_;
  ErrorContext ctx_;
};

// Invalid user-supplied arguments or parameters: tools exit with code 2 instead of 1.
class UsageError : public Error {
 public:
  using Error::Error;
};

}  // namespace psa
