#include "quatbezier/errors.hpp"

#include <charconv>
#include <cmath>
#include <sstream>

namespace quatbezier {

std::string format_number(double v) {
    if (std::isnan(v)) return "nan";
    if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
    char buf[64];
    const auto res = std::to_chars(buf, buf + sizeof buf, v);
    return std::string(buf, res.ptr);
}

namespace {

std::string row_text(const double* q) {
    std::ostringstream s;
    s << "(" << format_number(q[0]) << ", " << format_number(q[1]) << ", "
      << format_number(q[2]) << ", " << format_number(q[3]) << ")";
    return s.str();
}

}  // namespace

void validate_quat(const double* q, const std::string& label) {
    if (!(std::isfinite(q[0]) && std::isfinite(q[1]) && std::isfinite(q[2]) &&
          std::isfinite(q[3]))) {
        throw InputError(label + " = " + row_text(q) + " is not finite");
    }
    // Scaled so that huge finite components do not overflow the squares.
    const double big = std::fmax(std::fmax(std::fabs(q[0]), std::fabs(q[1])),
                                 std::fmax(std::fabs(q[2]), std::fabs(q[3])));
    double norm = 0.0;
    if (big > 0.0) {
        const double a = q[0] / big, b = q[1] / big, c = q[2] / big, d = q[3] / big;
        norm = big * std::sqrt(a * a + b * b + c * c + d * d);
    }
    if (!(norm >= kMinQuatNorm)) {
        throw InputError(label + " = " + row_text(q) +
                         " has zero length: it is not an orientation");
    }
}

void validate_quats(const double* quats, std::size_t n, const char* what) {
    for (std::size_t i = 0; i < n; ++i) {
        validate_quat(quats + 4 * i, std::string(what) + "[" + std::to_string(i) + "]");
    }
}

void validate_finite(const double* values, std::size_t n, const char* what) {
    for (std::size_t i = 0; i < n; ++i) {
        if (!std::isfinite(values[i])) {
            throw InputError(std::string(what) + "[" + std::to_string(i) + "] is " +
                             format_number(values[i]) + ": times must be finite");
        }
    }
}

void validate_keys(const double* times, const double* quats, std::size_t n) {
    if (n == 0) throw InputError("no keys: key_times and key_quats are empty (need at least one key)");
    validate_finite(times, n, "key_times");
    validate_quats(quats, n, "key_quats");
    for (std::size_t i = 1; i < n; ++i) {
        if (!(times[i] > times[i - 1])) {
            throw InputError("key times must be strictly increasing: key_times[" +
                             std::to_string(i) + "] = " + format_number(times[i]) +
                             " is not after key_times[" + std::to_string(i - 1) +
                             "] = " + format_number(times[i - 1]));
        }
        // The curves divide by the gap: it and its reciprocal must be finite.
        const double gap = times[i] - times[i - 1];
        if (!std::isfinite(gap) || !std::isfinite(1.0 / gap)) {
            throw InputError("key_times[" + std::to_string(i) + "] - key_times[" +
                             std::to_string(i - 1) + "] = " + format_number(gap) +
                             " frames cannot be divided by: gaps between keys must lie "
                             "between 1e-300 and 1e300 frames");
        }
    }
}

}  // namespace quatbezier
