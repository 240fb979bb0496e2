// track2act robot: RobotInterface, SafeRobot (limits), the closed-loop Executor and the policy corrector.
#pragma once

#include <track2act/robot/robot_interface.hpp>
#include <track2act/robot/safety.hpp>
#include <track2act/robot/executor.hpp>
#include <track2act/robot/policy_corrector.hpp>
