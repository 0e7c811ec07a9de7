#pragma once
// Checking a psa::Error's message: the tests assert that errors name the file, line and values.
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "psa/common/error.hpp"

namespace psa::test {

// Runs `body`, expects a psa::Error whose what() contains every one of `parts`; returns the message.
inline std::string expect_psa_error(const std::function<void()>& body, const std::vector<std::string>& parts) {
  try {
    body();
  } catch (const Error& e) {
    const std::string what = e.what();
    for (const std::string& p : parts) EXPECT_NE(what.find(p), std::string::npos) << "'" << p << "' not in: " << what;
    return what;
  }
  ADD_FAILURE() << "expected a psa::Error";
  return {};
}

}  // namespace psa::test
