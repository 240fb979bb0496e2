// Typed reading of JSON that came from a user's file. A missing key, a wrong type, a non-finite or
// out-of-range number is a FormatError that names the file and the field's path, e.g.
//   "task.json: scene.objects[0].kind: expected a string, found an array".
// No nlohmann exception escapes: every accessor checks the type before it converts.
#pragma once

#include <track2act/core/error.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <cstddef>
#include <string>
#include <vector>

namespace t2a::io {

// A view of one JSON value and where it sits in its file. Cheap to copy; it refers to the parsed
// document, which must outlive it.
class JsonField {
 public:
  JsonField(const nlohmann::json& value, std::string source, std::string path = {})
      : value_(&value), source_(std::move(source)), path_(std::move(path)) {}

  const nlohmann::json& json() const { return *value_; }
  // "task.json: scene.objects[0]" (the file alone at the root).
  std::string where() const { return path_.empty() ? source_ : source_ + ": " + path_; }

  bool is_object() const { return value_->is_object(); }
  bool is_array() const { return value_->is_array(); }
  // True when this is an object that holds `key` (false for any other type).
  bool has(const std::string& key) const { return value_->is_object() && value_->contains(key); }

  // A required member of an object.
  JsonField operator[](const std::string& key) const {
    expect_object();
    const auto it = value_->find(key);
    if (it == value_->end()) fail("missing '" + key + "'");
    return JsonField(*it, source_, path_.empty() ? key : path_ + "." + key);
  }
  // An element of an array (bounds-checked).
  JsonField operator[](std::size_t i) const {
    expect_array();
    if (i >= value_->size())
      fail("has no element " + std::to_string(i) + " (" + std::to_string(value_->size()) + " elements)");
    return JsonField((*value_)[i], source_, path_ + "[" + std::to_string(i) + "]");
  }
  std::size_t size() const {
    expect_array();
    return value_->size();
  }

  const JsonField& expect_object() const {
    if (!value_->is_object()) fail_type("an object");
    return *this;
  }
  const JsonField& expect_array() const {
    if (!value_->is_array()) fail_type("an array");
    return *this;
  }

  std::string string() const {
    if (!value_->is_string()) fail_type("a string");
    return value_->get<std::string>();
  }
  bool boolean() const {
    if (!value_->is_boolean()) fail_type("a boolean");
    return value_->get<bool>();
  }
  // A finite number.
  double number() const {
    if (!value_->is_number()) fail_type("a number");
    const double v = value_->get<double>();
    if (!std::isfinite(v)) fail("must be a finite number");
    return v;
  }
  // A finite number in [min, max].
  double number(double min, double max) const {
    const double v = number();
    if (v < min || v > max)
      fail("is " + format_number(v) + ", outside " + format_number(min) + ".." + format_number(max));
    return v;
  }
  // An integer in [min, max].
  long long integer(long long min, long long max) const {
    if (!value_->is_number_integer()) fail_type("an integer");
    const bool is_unsigned = value_->is_number_unsigned();
    if (is_unsigned && value_->get<unsigned long long>() > static_cast<unsigned long long>(max)) {
      fail("is " + value_->dump() + ", outside " + std::to_string(min) + ".." + std::to_string(max));
    }
    const long long v = value_->get<long long>();
    if (v < min || v > max)
      fail("is " + std::to_string(v) + ", outside " + std::to_string(min) + ".." + std::to_string(max));
    return v;
  }
  // An array of exactly n finite numbers.
  std::vector<double> numbers(std::size_t n) const {
    if (!value_->is_array() || value_->size() != n) fail("expected an array of " + std::to_string(n) + " numbers");
    std::vector<double> out(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = (*this)[i].number();
    return out;
  }

  // Optional members: the fallback when the key is absent, the checked value when present.
  std::string string_or(const std::string& key, const std::string& fallback) const {
    return has(key) ? (*this)[key].string() : fallback;
  }
  double number_or(const std::string& key, double fallback) const {
    return has(key) ? (*this)[key].number() : fallback;
  }
  bool boolean_or(const std::string& key, bool fallback) const { return has(key) ? (*this)[key].boolean() : fallback; }

  [[noreturn]] void fail(const std::string& what) const { throw FormatError(where() + ": " + what); }

 private:
  [[noreturn]] void fail_type(const char* expected) const {
    fail(std::string("expected ") + expected + ", found " + article(value_->type_name()));
  }
  static std::string article(const char* type) {
    const std::string t = type;
    return (t == "array" || t == "object") ? "an " + t : (t == "null" ? t : "a " + t);
  }
  static std::string format_number(double v) {
    std::string s = std::to_string(v);
    // to_string prints six decimals: drop trailing zeros for readable messages ("0.25", not "0.250000").
    if (s.find('.') != std::string::npos) {
      s.erase(s.find_last_not_of('0') + 1);
      if (s.back() == '.') s.pop_back();
    }
    return s;
  }

  const nlohmann::json* value_;
  std::string source_;
  std::string path_;
};

}  // namespace t2a::io
