#include <track2act/core/error.hpp>

#include <gtest/gtest.h>

TEST(Error, SubclassesAreCaughtAsErrorWithTheirMessage) {
  try {
    throw t2a::FormatError("weights.safetensors: header is not JSON");
  } catch (const t2a::Error& e) {
    EXPECT_STREQ(e.what(), "weights.safetensors: header is not JSON");
    return;
  }
  FAIL() << "FormatError was not caught as t2a::Error";
}
