// track2act policy: the open-loop plan, plan_from_tracks, the residual policy and the composition of residuals.
#pragma once

#include <track2act/policy/open_loop_plan.hpp>
#include <track2act/policy/plan_from_tracks.hpp>
#include <track2act/policy/residual.hpp>
#include <track2act/policy/residual_policy.hpp>
#include <track2act/policy/track_planner_options.hpp>
