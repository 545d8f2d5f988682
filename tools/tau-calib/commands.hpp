#pragma once
// The tau-calib commands of issue 29 (each in its own file); main.cpp holds the others.
#include <cstdint>

#include "common.hpp"

namespace tau::calib_tool {

/// analyze --frame tracker (tracker_frame.cpp).
int analyze_tracker(const Args& a, const kin::Geometry& g, int poses, std::uint64_t seed);
/// reframe (tracker_frame.cpp).
int cmd_reframe(const Args& a);
/// poses (poses.cpp).
int cmd_poses(const Args& a);
/// verify --measurements (held_out.cpp).
int cmd_verify_heldout(const Args& a);

}  // namespace tau::calib_tool
