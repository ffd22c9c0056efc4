// Input validation for the public entry points. Every broken contract throws
// InputError (a std::invalid_argument, which pybind11 turns into ValueError)
// with a message that names the offending key or sample index.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>

namespace quatbezier {

class InputError : public std::invalid_argument {
public:
    using std::invalid_argument::invalid_argument;
};

/// Quaternions shorter than this are refused as zero-length: their direction
/// (the orientation) is rounding noise.
constexpr double kMinQuatNorm = 1e-12;

/// Shortest round-trip text of a double ("10.0000001", "nan", "inf").
std::string format_number(double v);

/// Keys: n > 0, times finite and strictly increasing, quaternions finite and
/// not zero-length. quats are rows (w, x, y, z).
void validate_keys(const double* times, const double* quats_wxyz, std::size_t n);

/// One quaternion (finite, not zero-length); `label` names it in the message.
void validate_quat(const double* q_wxyz, const std::string& label);

/// Quaternions only (finite, not zero-length); `what` names the argument.
void validate_quats(const double* quats_wxyz, std::size_t n, const char* what);

/// Sample times (or slerp parameters): all finite; `what` names the argument.
void validate_finite(const double* values, std::size_t n, const char* what);

}  // namespace quatbezier
