// Safetensors files: an 8-byte little-endian header length N, N bytes of JSON header
// {"name": {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {str: str}}, then the raw
// little-endian tensor bytes, which must be covered exactly (no gaps, no overlaps). The reader maps
// the file and validates everything before any tensor is touched; every defect is a FormatError.
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/io/mapped_file.hpp>

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <unordered_map>
#include <vector>

namespace t2a::io {

enum class Dtype { kBool, kU8, kI8, kI16, kI32, kI64, kF16, kBF16, kF32, kF64 };

inline std::size_t dtype_size(Dtype d) {
  switch (d) {
    case Dtype::kBool:
    case Dtype::kU8:
    case Dtype::kI8: return 1;
    case Dtype::kI16:
    case Dtype::kF16:
    case Dtype::kBF16: return 2;
    case Dtype::kI32:
    case Dtype::kF32: return 4;
    case Dtype::kI64:
    case Dtype::kF64: return 8;
  }
  return 0;
}

inline const char* dtype_name(Dtype d) {
  switch (d) {
    case Dtype::kBool: return "BOOL";
    case Dtype::kU8: return "U8";
    case Dtype::kI8: return "I8";
    case Dtype::kI16: return "I16";
    case Dtype::kI32: return "I32";
    case Dtype::kI64: return "I64";
    case Dtype::kF16: return "F16";
    case Dtype::kBF16: return "BF16";
    case Dtype::kF32: return "F32";
    case Dtype::kF64: return "F64";
  }
  return "?";
}

// Parses a dtype name; false when the name is not one of ours.
inline bool parse_dtype(const std::string& s, Dtype& out) {
  static const std::pair<const char*, Dtype> names[] = {
      {"BOOL", Dtype::kBool}, {"U8", Dtype::kU8},   {"I8", Dtype::kI8},     {"I16", Dtype::kI16}, {"I32", Dtype::kI32},
      {"I64", Dtype::kI64},   {"F16", Dtype::kF16}, {"BF16", Dtype::kBF16}, {"F32", Dtype::kF32}, {"F64", Dtype::kF64}};
  for (const auto& [name, d] : names) {
    if (s == name) {
      out = d;
      return true;
    }
  }
  return false;
}

// IEEE half and bfloat16 bit patterns to float.
inline float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = static_cast<std::uint32_t>(h & 0x8000u) << 16;
  std::uint32_t exponent = (h >> 10) & 0x1fu;
  std::uint32_t mantissa = h & 0x3ffu;
  std::uint32_t bits;
  if (exponent == 0x1f) {
    bits = sign | 0x7f800000u | (mantissa << 13);  // Inf or NaN
  } else if (exponent != 0) {
    bits = sign | ((exponent + 112) << 23) | (mantissa << 13);
  } else if (mantissa == 0) {
    bits = sign;  // +-0
  } else {        // subnormal: normalise
    exponent = 113;
    while ((mantissa & 0x400u) == 0) {
      mantissa <<= 1;
      --exponent;
    }
    bits = sign | (exponent << 23) | ((mantissa & 0x3ffu) << 13);
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

inline float bfloat16_to_float(std::uint16_t b) {
  const std::uint32_t bits = static_cast<std::uint32_t>(b) << 16;
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

// Where a tensor sits and what it holds. Offsets are relative to the start of the data section.
struct TensorInfo {
  std::string name;
  Dtype dtype = Dtype::kF32;
  std::vector<std::int64_t> shape;
  std::size_t begin = 0;
  std::size_t end = 0;

  std::size_t num_elements() const {
    std::size_t n = 1;
    for (auto d : shape) n *= static_cast<std::size_t>(d);
    return n;
  }
  std::size_t num_bytes() const { return end - begin; }
};

inline std::string shape_string(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) s += (i ? ", " : "") + std::to_string(shape[i]);
  return s + (shape.size() == 1 ? ",)" : ")");
}

namespace detail {

// Largest header the reader accepts; the reference implementation has the same cap.
constexpr std::uint64_t kMaxHeaderBytes = 100u << 20;
// Largest accepted dimension, so that shape products cannot overflow before they are checked.
constexpr std::uint64_t kMaxDimension = std::uint64_t{1} << 40;

inline std::size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diag = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

// Parses the header JSON, rejecting duplicate keys and nesting deeper than a safetensors header has.
inline nlohmann::json parse_header_json(const char* begin, const char* end, const std::string& source) {
  std::vector<std::set<std::string>> keys_per_object;
  auto callback = [&](int depth, nlohmann::json::parse_event_t event, nlohmann::json& parsed) {
    using E = nlohmann::json::parse_event_t;
    if (depth > 3) throw FormatError(source + ": header JSON is nested deeper than a safetensors header");
    if (event == E::object_start) keys_per_object.emplace_back();
    if (event == E::object_end && !keys_per_object.empty()) keys_per_object.pop_back();
    if (event == E::key && !keys_per_object.empty()) {
      const std::string key = parsed.get<std::string>();
      if (!keys_per_object.back().insert(key).second) {
        throw FormatError(source + ": header has the key '" + key + "' twice");
      }
    }
    return true;
  };
  if (std::find(begin, end, '\0') != end) {
    throw FormatError(source + ": header is not valid JSON: it contains a NUL byte");  // the parser would stop there
  }
  try {
    return nlohmann::json::parse(begin, end, callback);
  } catch (const nlohmann::json::exception& e) {
    throw FormatError(source + ": header is not valid JSON: " + e.what());
  }
}

inline std::uint64_t json_unsigned(const nlohmann::json& v, const std::string& what, const std::string& source) {
  if (v.is_number_integer() && !v.is_number_unsigned()) {
    throw FormatError(source + ": " + what + " is negative (" + v.dump() + ")");
  }
  if (!v.is_number_unsigned()) throw FormatError(source + ": " + what + " is not a non-negative integer");
  return v.get<std::uint64_t>();
}

inline TensorInfo parse_tensor_entry(const std::string& name, const nlohmann::json& entry, std::size_t data_size,
                                     const std::string& source) {
  const std::string where = source + ": tensor '" + name + "'";
  if (!entry.is_object()) throw FormatError(where + ": entry is not an object");
  for (const auto& [key, value] : entry.items()) {
    (void)value;
    if (key != "dtype" && key != "shape" && key != "data_offsets") {
      throw FormatError(where + ": unexpected key '" + key + "'");
    }
  }
  if (!entry.contains("dtype") || !entry["dtype"].is_string()) throw FormatError(where + ": missing string 'dtype'");
  if (!entry.contains("shape") || !entry["shape"].is_array()) throw FormatError(where + ": missing array 'shape'");
  if (!entry.contains("data_offsets") || !entry["data_offsets"].is_array() || entry["data_offsets"].size() != 2) {
    throw FormatError(where + ": 'data_offsets' must be an array [begin, end]");
  }
  TensorInfo info;
  info.name = name;
  const std::string dtype = entry["dtype"].get<std::string>();
  if (!parse_dtype(dtype, info.dtype)) throw FormatError(where + ": unknown dtype '" + dtype + "'");

  std::uint64_t elements = 1;
  bool zero = false;
  for (const auto& d : entry["shape"]) {
    const std::uint64_t dim = json_unsigned(d, "a dimension of tensor '" + name + "'", source);
    if (dim > kMaxDimension) throw FormatError(where + ": absurd dimension " + std::to_string(dim));
    info.shape.push_back(static_cast<std::int64_t>(dim));
    if (dim == 0) zero = true;
    if (!zero && elements > std::numeric_limits<std::uint64_t>::max() / dim) {
      throw FormatError(where + ": shape " + shape_string(info.shape) + " overflows");
    }
    elements = zero ? 0 : elements * dim;
  }
  const std::uint64_t begin = json_unsigned(entry["data_offsets"][0], "data_offsets[0] of '" + name + "'", source);
  const std::uint64_t end = json_unsigned(entry["data_offsets"][1], "data_offsets[1] of '" + name + "'", source);
  if (begin > end) {
    throw FormatError(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                      "] end before they begin");
  }
  if (end > data_size) {
    throw FormatError(where + ": data_offsets [" + std::to_string(begin) + ", " + std::to_string(end) +
                      "] out of range: the data section has " + std::to_string(data_size) + " bytes");
  }
  if (elements > data_size || elements * dtype_size(info.dtype) != end - begin) {
    throw FormatError(where + ": " + std::to_string(end - begin) + " bytes do not match dtype " + dtype + " x shape " +
                      shape_string(info.shape));
  }
  info.begin = static_cast<std::size_t>(begin);
  info.end = static_cast<std::size_t>(end);
  return info;
}

// The tensors must tile the data section exactly, in some order.
inline void check_tiling(std::vector<const TensorInfo*> order, std::size_t data_size, const std::string& source) {
  std::sort(order.begin(), order.end(), [](const TensorInfo* a, const TensorInfo* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  std::size_t cursor = 0;
  const TensorInfo* previous = nullptr;
  for (const TensorInfo* t : order) {
    if (t->begin < cursor) {
      throw FormatError(source + ": tensors '" + previous->name + "' and '" + t->name + "' overlap");
    }
    if (t->begin > cursor) {
      throw FormatError(source + ": gap of " + std::to_string(t->begin - cursor) + " bytes before tensor '" + t->name +
                        "'");
    }
    cursor = t->end;
    previous = t;
  }
  if (cursor != data_size) {
    throw FormatError(source + ": " + std::to_string(data_size - cursor) + " bytes after the last tensor");
  }
}

template <class T>
inline T load_le(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));  // the data may be unaligned; hosts are little-endian (checked below)
  return v;
}

inline bool host_is_little_endian() {
  const std::uint16_t one = 1;
  std::uint8_t first;
  std::memcpy(&first, &one, 1);
  return first == 1;
}

}  // namespace detail

// A validated safetensors file. Copies share the mapped bytes; the class is immutable.
class SafeTensors {
 public:
  // Maps and validates a file. Throws IoError (cannot read) or FormatError (malformed).
  static SafeTensors open(const std::string& path) { return SafeTensors(map_file(path), path); }

  // Validates bytes held in memory; `source` names them in error messages.
  static SafeTensors from_bytes(std::vector<std::uint8_t> bytes, std::string source = "<memory>") {
    return SafeTensors(own_bytes(std::move(bytes)), std::move(source));
  }

  const std::string& source() const { return source_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  // The metadata value for `key`, or `fallback` when absent.
  std::string metadata_or(const std::string& key, const std::string& fallback) const {
    auto it = metadata_.find(key);
    return it == metadata_.end() ? fallback : it->second;
  }

  std::size_t size() const { return tensors_.size(); }
  bool contains(const std::string& name) const { return index_.count(name) != 0; }
  // Tensor names in the order of their data.
  std::vector<std::string> names() const {
    std::vector<std::string> out;
    for (const auto& t : tensors_) out.push_back(t.name);
    return out;
  }
  const std::vector<TensorInfo>& tensors() const { return tensors_; }

  // The tensor called `name`; NotFoundError names it and lists the nearest names in the file.
  const TensorInfo& info(const std::string& name) const {
    auto it = index_.find(name);
    if (it == index_.end()) throw NotFoundError(source_ + ": no tensor '" + name + "'" + nearest_names(name));
    return tensors_[it->second];
  }

  // Raw little-endian bytes of a tensor (not necessarily aligned).
  const std::uint8_t* bytes(const TensorInfo& t) const { return bytes_->data() + data_start_ + t.begin; }

  // Converts a numeric tensor to float into `out`, which must hold exactly num_elements() values.
  void read_float(const std::string& name, float* out, std::size_t count) const {
    const TensorInfo& t = info(name);
    if (count != t.num_elements()) {
      throw ShapeError(source_ + ": tensor '" + name + "' has " + std::to_string(t.num_elements()) +
                       " elements, the destination " + std::to_string(count));
    }
    convert(t, out);
  }
  void read_double(const std::string& name, double* out, std::size_t count) const {
    const TensorInfo& t = info(name);
    if (count != t.num_elements()) {
      throw ShapeError(source_ + ": tensor '" + name + "' has " + std::to_string(t.num_elements()) +
                       " elements, the destination " + std::to_string(count));
    }
    convert(t, out);
  }
  std::vector<float> to_float(const std::string& name) const {
    std::vector<float> out(info(name).num_elements());
    read_float(name, out.data(), out.size());
    return out;
  }
  std::vector<double> to_double(const std::string& name) const {
    std::vector<double> out(info(name).num_elements());
    read_double(name, out.data(), out.size());
    return out;
  }
  // Integer tensors (BOOL, U8, I8, I16, I32, I64) widened to int64; floats are refused.
  std::vector<std::int64_t> to_int64(const std::string& name) const {
    const TensorInfo& t = info(name);
    if (t.dtype == Dtype::kF16 || t.dtype == Dtype::kBF16 || t.dtype == Dtype::kF32 || t.dtype == Dtype::kF64) {
      throw FormatError(source_ + ": tensor '" + name + "' is " + dtype_name(t.dtype) + ", expected an integer dtype");
    }
    std::vector<std::int64_t> out(t.num_elements());
    convert(t, out.data());
    return out;
  }

  // Throws ShapeError unless tensor `name` has exactly `shape`.
  void expect_shape(const std::string& name, const std::vector<std::int64_t>& shape) const {
    const TensorInfo& t = info(name);
    if (t.shape != shape) {
      throw ShapeError(source_ + ": tensor '" + name + "' has shape " + shape_string(t.shape) + ", expected " +
                       shape_string(shape));
    }
  }

 private:
  SafeTensors(std::shared_ptr<const ByteSource> bytes, std::string source)
      : bytes_(std::move(bytes)), source_(std::move(source)) {
    parse();
  }

  void parse() {
    if (!detail::host_is_little_endian()) throw Error("track2act's safetensors reader needs a little-endian host");
    const std::size_t file_size = bytes_->size();
    if (file_size < 8) {
      throw FormatError(source_ + ": file shorter than 8 bytes (" + std::to_string(file_size) +
                        "), not a safetensors file");
    }
    const std::uint64_t header_size = detail::load_le<std::uint64_t>(bytes_->data());
    if (header_size > file_size - 8) {
      throw FormatError(source_ + ": header length " + std::to_string(header_size) + " runs beyond the file (" +
                        std::to_string(file_size) + " bytes)");
    }
    if (header_size > detail::kMaxHeaderBytes) {
      throw FormatError(source_ + ": header length " + std::to_string(header_size) + " exceeds the 100 MiB limit");
    }
    data_start_ = 8 + static_cast<std::size_t>(header_size);
    const std::size_t data_size = file_size - data_start_;
    const char* text = reinterpret_cast<const char*>(bytes_->data() + 8);
    const nlohmann::json header = detail::parse_header_json(text, text + header_size, source_);
    if (!header.is_object()) throw FormatError(source_ + ": header is not a JSON object");

    for (const auto& [name, entry] : header.items()) {
      if (name == "__metadata__") {
        parse_metadata(entry);
        continue;
      }
      index_.emplace(name, tensors_.size());
      tensors_.push_back(detail::parse_tensor_entry(name, entry, data_size, source_));
    }
    std::vector<const TensorInfo*> order;
    for (const auto& t : tensors_) order.push_back(&t);
    detail::check_tiling(order, data_size, source_);
    std::stable_sort(tensors_.begin(), tensors_.end(),
                     [](const TensorInfo& a, const TensorInfo& b) { return a.begin < b.begin; });
    for (std::size_t i = 0; i < tensors_.size(); ++i) index_[tensors_[i].name] = i;
  }

  void parse_metadata(const nlohmann::json& entry) {
    if (!entry.is_object()) throw FormatError(source_ + ": '__metadata__' is not an object");
    for (const auto& [key, value] : entry.items()) {
      if (!value.is_string()) throw FormatError(source_ + ": metadata '" + key + "' is not a string");
      metadata_[key] = value.get<std::string>();
    }
  }

  template <class Out>
  void convert(const TensorInfo& t, Out* out) const {
    const std::uint8_t* p = bytes(t);
    const std::size_t n = t.num_elements();
    if (n == 0) return;  // empty tensors: `out` may be null
    switch (t.dtype) {
      case Dtype::kF32:
        if constexpr (std::is_same_v<Out, float>) {
          std::memcpy(out, p, n * 4);
        } else {
          for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(detail::load_le<float>(p + 4 * i));
        }
        break;
      case Dtype::kF64:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(detail::load_le<double>(p + 8 * i));
        break;
      case Dtype::kF16:
        for (std::size_t i = 0; i < n; ++i)
          out[i] = static_cast<Out>(half_to_float(detail::load_le<std::uint16_t>(p + 2 * i)));
        break;
      case Dtype::kBF16:
        for (std::size_t i = 0; i < n; ++i)
          out[i] = static_cast<Out>(bfloat16_to_float(detail::load_le<std::uint16_t>(p + 2 * i)));
        break;
      case Dtype::kI64:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(detail::load_le<std::int64_t>(p + 8 * i));
        break;
      case Dtype::kI32:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(detail::load_le<std::int32_t>(p + 4 * i));
        break;
      case Dtype::kI16:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(detail::load_le<std::int16_t>(p + 2 * i));
        break;
      case Dtype::kI8:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(static_cast<std::int8_t>(p[i]));
        break;
      case Dtype::kU8:
      case Dtype::kBool:
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<Out>(p[i]);
        break;
    }
  }

  std::string nearest_names(const std::string& name) const {
    if (tensors_.empty()) return " (the file holds no tensors)";
    std::vector<std::pair<std::size_t, std::string>> scored;
    for (const auto& t : tensors_) scored.emplace_back(detail::edit_distance(name, t.name), t.name);
    const std::size_t k = std::min<std::size_t>(3, scored.size());
    std::partial_sort(scored.begin(), scored.begin() + static_cast<std::ptrdiff_t>(k), scored.end());
    std::string out = "; nearest names:";
    for (std::size_t i = 0; i < k; ++i) out += (i ? ", '" : " '") + scored[i].second + "'";
    return out;
  }

  std::shared_ptr<const ByteSource> bytes_;
  std::string source_;
  std::size_t data_start_ = 0;
  std::vector<TensorInfo> tensors_;
  std::unordered_map<std::string, std::size_t> index_;
  std::map<std::string, std::string> metadata_;
};

// Builds a safetensors file in memory: tensors in the order added, header padded to 8 bytes.
class SafeTensorsWriter {
 public:
  void add(const std::string& name, Dtype dtype, const std::vector<std::int64_t>& shape, const void* data,
           std::size_t num_bytes) {
    if (name.empty() || name == "__metadata__")
      throw InvalidArgument("SafeTensorsWriter: bad tensor name '" + name + "'");
    for (const auto& t : tensors_) {
      if (t.name == name) throw InvalidArgument("SafeTensorsWriter: tensor '" + name + "' added twice");
    }
    std::size_t elements = 1;
    for (auto d : shape) {
      if (d < 0) throw InvalidArgument("SafeTensorsWriter: tensor '" + name + "' has a negative dimension");
      elements *= static_cast<std::size_t>(d);
    }
    if (elements * dtype_size(dtype) != num_bytes) {
      throw ShapeError("SafeTensorsWriter: tensor '" + name + "': " + std::to_string(num_bytes) +
                       " bytes do not match " + dtype_name(dtype) + " x " + shape_string(shape));
    }
    TensorInfo info;
    info.name = name;
    info.dtype = dtype;
    info.shape = shape;
    info.begin = data_.size();
    info.end = data_.size() + num_bytes;
    if (num_bytes > 0) {
      const auto* p = static_cast<const std::uint8_t*>(data);
      data_.insert(data_.end(), p, p + num_bytes);
    }
    tensors_.push_back(std::move(info));
  }
  void add_f32(const std::string& name, const std::vector<std::int64_t>& shape, const float* data) {
    std::size_t n = 1;
    for (auto d : shape) n *= static_cast<std::size_t>(std::max<std::int64_t>(d, 0));
    add(name, Dtype::kF32, shape, data, n * sizeof(float));
  }
  void set_metadata(const std::string& key, const std::string& value) { metadata_[key] = value; }

  std::vector<std::uint8_t> serialize() const {
    nlohmann::json header = nlohmann::json::object();
    if (!metadata_.empty()) header["__metadata__"] = metadata_;
    for (const auto& t : tensors_) {
      header[t.name] = {{"dtype", dtype_name(t.dtype)}, {"shape", t.shape}, {"data_offsets", {t.begin, t.end}}};
    }
    std::string text = header.dump();
    text.append((8 - text.size() % 8) % 8, ' ');
    const std::uint64_t n = text.size();
    std::vector<std::uint8_t> out(8 + text.size() + data_.size());
    std::memcpy(out.data(), &n, 8);
    std::memcpy(out.data() + 8, text.data(), text.size());
    if (!data_.empty()) std::memcpy(out.data() + 8 + text.size(), data_.data(), data_.size());
    return out;
  }

  void write(const std::string& path) const {
    const auto bytes = serialize();
    std::ofstream f(path, std::ios::binary | std::ios::trunc);
    if (!f) throw IoError(path + ": cannot open for writing");
    f.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (!f) throw IoError(path + ": write failed");
  }

 private:
  std::vector<TensorInfo> tensors_;
  std::vector<std::uint8_t> data_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace t2a::io
