// Key reduction (the add-on's ADAPTIVE density): the fewest of a set of
// candidate keys such that Blender's own per-channel evaluation between
// consecutive kept keys stays within an angular tolerance of the curve.
//
// Blender's Bezier segment with handles a third of the gap long is the cubic
// Hermite of the two keys' values and one-sided slopes, channel by channel;
// it turns the channels into a rotation as below (channels_to_quat). Errors
// are rotation angles (radians) measured at every candidate frame and at
// samples at most `spacing` frames apart inside each candidate gap, against
// the curve there: the result holds at every sample by construction.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "quatbezier/curve.hpp"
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

struct Reduction {
    std::vector<std::size_t> kept;  // increasing candidate indices, first and last included
    double max_error = 0;           // radians, the largest over every sample of every kept segment
};

/// The fewest candidates (frames: m increasing; values, slopes_left,
/// slopes_right: m rows of layout.channels(), d(value)/d(frame) just before
/// and just after each candidate) keeping every `forced` one (and the first
/// and last), such that the Hermite between consecutive kept keys stays within
/// `tolerance` radians of `curve` at every sample. Greedy: from each kept key,
/// the farthest end that passes (a reach predicted from the previous segment,
/// then doubled or bisected). A single candidate gap is always accepted; if
/// even it exceeds the tolerance, max_error says so. Independent stretches
/// between forced keys run on several threads (threads = 0: default).
Reduction reduce_keys(const Curve& curve, const ChannelLayout& layout, const double* frames,
                      const double* values, const double* slopes_left, const double* slopes_right,
                      const std::uint8_t* forced, std::size_t m, double tolerance, double spacing,
                      unsigned threads = 0);

}  // namespace quatbezier
