// track2act pipeline: the whole episode in one call (run_pipeline: tracks, plan, closed-loop execution over any
// RobotInterface behind SafeRobot) and the residual policy as the executor's corrector.
#pragma once

#include <track2act/pipeline/policy_corrector.hpp>
#include <track2act/pipeline/run_pipeline.hpp>
