// Exceptions thrown by track2act. Every message names what was wrong (file, tensor, shape, index).
// Where failure is an expected outcome (RANSAC finding no pose, a dropped query point) the library
// returns a status instead; exceptions are for misuse and for malformed input.
#pragma once

#include <stdexcept>
#include <string>

namespace t2a {

// Base of every exception the library throws.
class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// A file or buffer does not follow its format (safetensors, JSON, image, scene).
class FormatError : public Error {
 public:
  using Error::Error;
};

// A file could not be opened, read, mapped or written.
class IoError : public Error {
 public:
  using Error::Error;
};

// Tensor or array dimensions that do not fit together.
class ShapeError : public Error {
 public:
  using Error::Error;
};

// A name looked up in a container that does not hold it (a tensor in a weights file, ...).
class NotFoundError : public Error {
 public:
  using Error::Error;
};

// An argument outside its documented domain (negative size, NaN where a number is required, ...).
class InvalidArgument : public Error {
 public:
  using Error::Error;
};

// Something this processor or build cannot do (the bf16 path without AVX512_BF16, ...).
class UnsupportedError : public Error {
 public:
  using Error::Error;
};

}  // namespace t2a
