// Helpers shared by the io tests.
#pragma once

#include <track2act/core/error.hpp>

#include <string>

namespace t2a_test {

// The message of the FormatError that `f` throws ("" when it throws nothing).
template <class F>
std::string format_error_of(F&& f) {
  try {
    f();
  } catch (const t2a::FormatError& e) {
    return e.what();
  }
  return "";
}

}  // namespace t2a_test
