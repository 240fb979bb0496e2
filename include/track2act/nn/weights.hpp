// Weights by name: a view of a safetensors file that hands out tensors by their PyTorch state_dict names,
// checks every shape, and remembers what was taken so that a model can refuse tensors it does not know.
#pragma once

#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include <track2act/core/error.hpp>
#include <track2act/io/safetensors.hpp>

namespace t2a::nn {

class WeightStore {
 public:
  explicit WeightStore(const io::SafeTensors& file) : file_(file) {}

  const io::SafeTensors& file() const { return file_; }
  bool contains(const std::string& name) const { return file_.contains(name); }
  // Shape of tensor `name`; NotFoundError (naming the nearest names) when absent.
  const std::vector<std::int64_t>& shape(const std::string& name) const { return file_.info(name).shape; }

  // Tensor `name` as float, which must have exactly `shape` (ShapeError naming it otherwise); marks it used.
  std::vector<float> take(const std::string& name, const std::vector<std::int64_t>& shape) {
    file_.expect_shape(name, shape);
    taken_.insert(name);
    return file_.to_float(name);
  }

  // Names in the file that nothing took (under `prefix` when given).
  std::vector<std::string> unused(const std::string& prefix = "") const {
    std::vector<std::string> out;
    for (const auto& t : file_.tensors()) {
      if (taken_.count(t.name) == 0 && t.name.compare(0, prefix.size(), prefix) == 0) out.push_back(t.name);
    }
    return out;
  }

  // Throws FormatError naming the tensors that nothing took, unless `allow_extra`.
  void check_all_used(bool allow_extra, const std::string& what) const {
    if (allow_extra) return;
    const auto extra = unused();
    if (extra.empty()) return;
    std::string list;
    for (std::size_t i = 0; i < extra.size() && i < 8; ++i) list += (i ? ", '" : "'") + extra[i] + "'";
    if (extra.size() > 8) list += ", ... (" + std::to_string(extra.size()) + " in all)";
    throw FormatError(file_.source() + ": unexpected tensor " + list + " for " + what +
                      " (set allow_extra_tensors to ignore tensors the model does not use)");
  }

 private:
  const io::SafeTensors& file_;
  std::set<std::string> taken_;
};

// Reads an integer metadata value; InvalidArgument naming the key when it is not a positive integer.
inline int metadata_positive_int(const io::SafeTensors& file, const std::string& key, int fallback) {
  const std::string text = file.metadata_or(key, "");
  if (text.empty()) return fallback;
  std::size_t used = 0;
  long v = 0;
  try {
    v = std::stol(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || v <= 0 || v > 1000000) {
    throw FormatError(file.source() + ": metadata '" + key + "' = '" + text + "' is not a positive integer");
  }
  return static_cast<int>(v);
}

}  // namespace t2a::nn
