// track2act: every stage. Include a stage's header instead (core, io, geometry, motion, nn, diffusion, predict, policy,
// robot, pipeline) to compile less; geometry.hpp keeps Ceres and CGAL out.
#pragma once

#include <track2act/core.hpp>
#include <track2act/diffusion.hpp>
#include <track2act/io.hpp>
#include <track2act/motion.hpp>
#include <track2act/nn.hpp>
#include <track2act/pipeline.hpp>
#include <track2act/policy.hpp>
#include <track2act/predict.hpp>
#include <track2act/robot.hpp>
