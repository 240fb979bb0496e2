// libFuzzer target: task files of the simulated robot (their scenes included) either load and validate or
// throw t2a::FormatError; no nlohmann exception escapes.
#include <t2a_sim/task_spec.hpp>

#include <cstddef>
#include <cstdint>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(data, data + size);
  } catch (const nlohmann::json::exception&) {
    return 0;  // not JSON at all: read_json_file reports that as a FormatError
  }
  try {
    const t2a::sim::TaskSpec task = t2a::sim::task_from_json(j, "fuzz");
    (void)t2a::sim::to_mjcf(task.scene);  // what the simulator would be given
  } catch (const t2a::FormatError&) {
  }
  return 0;
}
