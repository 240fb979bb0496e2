// track2act robot: RobotInterface, SafeRobot (limits) and the closed-loop Executor.
#pragma once

#include <track2act/robot/executor.hpp>
#include <track2act/robot/robot_interface.hpp>
#include <track2act/robot/safety.hpp>
