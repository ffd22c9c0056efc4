// Key reduction (the add-on's ADAPTIVE density): the fewest of a set of
// candidate keys such that Blender's own per-channel evaluation between
// consecutive kept keys stays within an angular tolerance of the curve.
//
// Blender's Bezier segment with handles a third of the gap long is the cubic
// Hermite of the two keys' values and one-sided slopes, channel by channel;
// it turns the channels into a rotation as Blender does (channels.hpp). Errors
// are rotation angles (radians) measured at every candidate frame and at
// samples at most `spacing` frames apart inside each candidate gap, against
// the curve there: the result holds at every sample by construction.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "quatbezier/channels.hpp"
#include "quatbezier/curve.hpp"
#include "quatbezier/quat.hpp"

namespace quatbezier {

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

/// EVERY_STEP's measurement (docs/MATH.md, "Keys Blender plays"): for each of
/// the m - 1 gaps between consecutive keys (frames, values, slopes_left,
/// slopes_right as for reduce_keys), the rotation angle in radians between
/// Blender's per-channel Hermite at the middle of the gap, in closed form
/// (y_i + y_j)/2 + h (s_i - s_j)/8, and `curve` there. out: m - 1 values.
void midgap_errors(const Curve& curve, const ChannelLayout& layout, const double* frames, const double* values,
                   const double* slopes_left, const double* slopes_right, std::size_t m, double* out,
                   unsigned threads = 0);

/// A reduction whose kept keys carry their own slopes, fitted to the samples.
struct FittedReduction {
    std::vector<std::size_t> kept;    // increasing candidate indices, first and last included
    std::vector<double> slopes_left;  // m rows of channels(): at kept keys the fitted slope arriving
    std::vector<double> slopes_right; // ... and leaving (other rows 0); d(value)/d(frame)
    double max_error = 0;             // radians, the largest over every sample of every kept segment
    double worst_frame = 0;           // the sample frame where it is (the first frame when there is none)
};

/// Key reduction with fitted handles (motion-capture reduction, docs/MATH.md
/// "Fewest keys, fitted"): the fewest candidates (frames: m increasing;
/// values: m rows) keeping every `forced` one (and both ends), such that
/// between consecutive kept keys i and j Blender's per-channel cubic with the
/// two keys' values and slopes fitted there stays within `tolerance` radians
/// of the truth at every sample strictly between them. The samples (n
/// increasing frames, holding every candidate frame) carry the truth as unit
/// quaternions (n rows w, x, y, z) and as channel values on the candidates'
/// branch (n rows). Each segment's two slopes (the leaving one at i, the
/// arriving one at j) are the least-squares fit of the cubic to the samples'
/// channel values, so kept keys may have a corner (different slopes on each
/// side). Greedy from each kept key to the farthest end that passes (doubled,
/// then bisected); a single candidate gap is always accepted, and max_error
/// says if even it exceeds the tolerance. Stretches between forced keys run
/// on several threads (threads = 0: default).
FittedReduction fit_keys(const ChannelLayout& layout, const double* frames, const double* values, std::size_t m,
                         const double* samples, const double* sample_quats, const double* sample_values,
                         std::size_t n, const std::uint8_t* forced, double tolerance, unsigned threads = 0);

/// Location reduction (docs/MATH.md "Location in the same pass"): as
/// fit_keys, for c plain channels (a location's x, y, z) whose error is the
/// Euclidean distance between the cubic's channel values and the samples'
/// (sample_values: n rows of c), in the channels' own units; tolerance and
/// max_error are in those units. The search is a shortest path: the fewest
/// keys, and among the ways to keep that many, the one with the most keys on
/// `preferred` candidates (the frames its rotation keeps: channels in sync
/// where that costs no key).
FittedReduction fit_vector_keys(std::size_t c, const double* frames, const double* values, std::size_t m,
                                const double* samples, const double* sample_values, std::size_t n,
                                const std::uint8_t* forced, const std::uint8_t* preferred, double tolerance,
                                unsigned threads = 0);

}  // namespace quatbezier
