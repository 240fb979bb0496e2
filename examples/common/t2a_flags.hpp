// Pipeline flags that every example program reads the same way (t2a-run, t2a-eval, t2a-make-dataset, t2a-spot),
// over the library alone so that t2a-spot needs no simulator to use them. Flags arrive as a name -> value map
// ("--planar-motion" -> "" for a switch).
#pragma once

#include <track2act/core/error.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/predict/endpoint_refinement.hpp>

#include <map>
#include <optional>
#include <string>

namespace t2a::flags {

using Args = std::map<std::string, std::string>;

// --refine-endpoints, --refine-groups or --refine-changes (at most one): the tracks' ends are refined against the
// goal image (predict::EndpointRefinementOptions::preset, pipeline::PipelineConfig::refine_endpoints); none: empty.
//   endpoints: each moving point's patch is matched near where the model put its end;
//   groups:    that, with the patches also turned by up to 45 degrees, a search radius of 0.4 of the image, and each
//              object's matched points lending their image motion to its other moving points;
//   changes:   groups, and the goal image's changes say which points move where the model is wrong about it.
inline std::optional<predict::EndpointRefinementOptions> refinement(const Args& a) {
  std::optional<predict::EndpointRefinementOptions> chosen;
  for (const char* name : {"endpoints", "groups", "changes"}) {
    if (!a.count(std::string("--refine-") + name)) continue;
    if (chosen) throw InvalidArgument("give at most one of --refine-endpoints, --refine-groups, --refine-changes");
    chosen = predict::EndpointRefinementOptions::preset(name);
  }
  return chosen;
}

// --max-residual-cm X or X,Y,Z: the residual mode's trust region (policy::parse_residual_limits_cm), cm in (0, 100]
// or "none": one value for every phase, or three for pre-grasp, grasp and move. Without the flag: empty (no limit).
inline std::optional<policy::ResidualLimits> residual_limits(const Args& a) {
  const auto it = a.find("--max-residual-cm");
  if (it == a.end()) return std::nullopt;
  try {
    return policy::parse_residual_limits_cm(it->second);
  } catch (const InvalidArgument& e) {
    throw InvalidArgument(std::string("--max-residual-cm: ") + e.what());
  }
}

}  // namespace t2a::flags
