// Blender's channel conventions, kept apart from the curve library (which
// knows only unit quaternions): how a rotation's F-curve channels are laid
// out, and the quaternion Blender builds from one row of them (docs/MATH.md,
// "Keys Blender plays": quaternion normalised; Euler the first axis of the
// order applied first; axis-angle with a zero axis the identity).
#pragma once

#include <cstddef>
#include <string>

#include "quatbezier/quat.hpp"

namespace quatbezier {

/// How a rotation's channels are stored. Quaternion: (w, x, y, z), normalised
/// as Blender does; Euler: (x, y, z) angles applied in `order`; AxisAngle:
/// (angle, x, y, z), a zero axis being the identity.
struct ChannelLayout {
    enum Kind { Quaternion, Euler, AxisAngle } kind = Quaternion;
    int axes[3] = {0, 1, 2};  // Euler: axis index of the first, second, third rotation

    std::size_t channels() const { return kind == Euler ? 3 : 4; }
};

/// kind: "quaternion" | "euler" | "axis_angle" (any case); order: an Euler
/// order such as "XYZ" (ignored for the others). Throws InputError.
ChannelLayout parse_layout(const std::string& kind, const std::string& order);

/// The unit quaternion Blender builds from one row of channel values.
Quat<double> channels_to_quat(const ChannelLayout& layout, const double* v);

}  // namespace quatbezier
