// The command line of the example programs, over CLI11: --help on every program, errors that name the flag, and
// the old spelling of a renamed flag answered with its new one. The pipeline's flags: t2a_pipeline_flags.hpp.
#pragma once

#include <track2act/core/error.hpp>

#include <CLI/CLI.hpp>

#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace t2a::cli {

// A flag that a former version spelled otherwise: given, the program says the new spelling instead of "unknown".
struct Renamed {
  const char* old_name;
  const char* new_name;
};

// Parses argv into the options bound to `app`. Returns -1 to go on, else the status to exit with: 0 after --help
// (printed on stdout), 2 for a bad command line (one line on stderr that names the flag).
inline int parse(CLI::App& app, int argc, char** argv, const std::vector<Renamed>& renamed = {}) {
  const std::string program = app.get_name();
  for (int i = 1; i < argc; ++i) {
    for (const Renamed& r : renamed) {
      if (std::string(argv[i]) == r.old_name) {
        std::fprintf(stderr, "%s: %s is now %s (see --help)\n", program.c_str(), r.old_name, r.new_name);
        return 2;
      }
    }
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp&) {
    std::printf("%s", app.help().c_str());
    return 0;
  } catch (const CLI::ParseError& e) {
    std::fprintf(stderr, "%s: %s (see --help)\n", program.c_str(), e.what());
    return 2;
  }
  return -1;
}

// An integer inside a flag's value ("ddim:20"'s 20): InvalidArgument naming `what` unless it is one in lo..hi.
inline long parse_int(const std::string& what, const std::string& text, long lo, long hi) {
  std::size_t used = 0;
  long x = 0;
  try {
    x = std::stol(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (text.empty() || used != text.size() || x < lo || x > hi) {
    throw InvalidArgument(what + " must be an integer in " + std::to_string(lo) + ".." + std::to_string(hi) +
                          ", got '" + text + "'");
  }
  return x;
}

}  // namespace t2a::cli
