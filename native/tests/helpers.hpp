// Test helpers: random keys and assertions that speak in degrees and keys.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "quatbezier/quat.hpp"
#include "quatbezier/slerp.hpp"

namespace qbtest {

using quatbezier::Quat;
using quatbezier::Vec3;

constexpr double kDeg = 180.0 / 3.141592653589793;

/// Uniformly distributed unit quaternion.
template <typename T = double>
Quat<T> random_quat(std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    for (;;) {
        const double w = n(rng), x = n(rng), y = n(rng), z = n(rng);
        const double len = std::sqrt(w * w + x * x + y * y + z * z);
        if (len > 1e-6) return quatbezier::quat_wxyz<T>(T(w / len), T(x / len), T(y / len), T(z / len));
    }
}

/// A random rotation of at most max_angle radians.
inline Quat<double> random_step(std::mt19937_64& rng, double max_angle) {
    std::normal_distribution<double> n(0.0, 1.0);
    std::uniform_real_distribution<double> a(0.0, max_angle);
    Vec3<double> axis(n(rng), n(rng), n(rng));
    axis = axis / std::sqrt(axis.x * axis.x + axis.y * axis.y + axis.z * axis.z);
    const double angle = a(rng);
    return quatbezier::quat_wxyz(std::cos(angle / 2), std::sin(angle / 2) * axis.x,
                                 std::sin(angle / 2) * axis.y, std::sin(angle / 2) * axis.z);
}

struct Keys {
    std::vector<double> t;
    std::vector<double> q;  // rows (w, x, y, z)
    std::size_t size() const { return t.size(); }
    Quat<double> quat(std::size_t i) const { return quatbezier::load_wxyz<double>(&q[4 * i]); }
};

/// n keys at irregular times (gaps in [0.3, 3] frames), consecutive keys at
/// most max_step radians apart, with random signs (the curve must not care).
inline Keys random_keys(std::mt19937_64& rng, std::size_t n, double max_step = 2.5) {
    std::uniform_real_distribution<double> gap(0.3, 3.0), start(-50.0, 50.0);
    std::bernoulli_distribution flip(0.3);
    Keys k;
    double t = start(rng);
    Quat<double> q = random_quat(rng);
    for (std::size_t i = 0; i < n; ++i) {
        if (i) {
            t += gap(rng);
            q = q * random_step(rng, max_step);
        }
        const Quat<double> s = flip(rng) ? -q : q;
        k.t.push_back(t);
        for (double c : {s.w, s.x, s.y, s.z}) k.q.push_back(c);
    }
    return k;
}

/// Rotation angle between two orientations, radians (sign-blind).
inline double angle_between(const Quat<double>& a, const Quat<double>& b) {
    return quatbezier::rotation_angle(quatbezier::normalized(a), quatbezier::normalized(b));
}

inline std::string describe(const Quat<double>& q) {
    std::ostringstream s;
    s.precision(17);
    s << "(" << q.w << ", " << q.x << ", " << q.y << ", " << q.z << ")";
    return s.str();
}

/// Same orientation within tol radians; the failure prints degrees and where.
inline ::testing::AssertionResult SameRotation(const Quat<double>& a, const Quat<double>& b,
                                               double tol, const std::string& where) {
    const double ang = angle_between(a, b);
    if (ang <= tol) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure()
           << where << ": rotations differ by " << ang * kDeg << " deg (" << ang
           << " rad, tolerance " << tol << " rad)\n  got      " << describe(a)
           << "\n  expected " << describe(b);
}

/// Same 4-vector (sign-sensitive), max component difference within tol.
inline ::testing::AssertionResult SameQuat(const Quat<double>& a, const Quat<double>& b, double tol,
                                           const std::string& where) {
    const double d = std::fmax(std::fmax(std::fabs(a.w - b.w), std::fabs(a.x - b.x)),
                               std::fmax(std::fabs(a.y - b.y), std::fabs(a.z - b.z)));
    if (d <= tol) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << where << ": quaternions differ by " << d << " (tolerance "
                                         << tol << ")\n  got      " << describe(a)
                                         << "\n  expected " << describe(b);
}

inline ::testing::AssertionResult SameVec(const Vec3<double>& a, const Vec3<double>& b, double tol,
                                          const std::string& where) {
    const Vec3<double> d = a - b;
    const double err = std::sqrt(d.x * d.x + d.y * d.y + d.z * d.z);
    if (err <= tol) return ::testing::AssertionSuccess();
    return ::testing::AssertionFailure() << where << ": vectors differ by " << err << " (tolerance "
                                         << tol << "): got (" << a.x << ", " << a.y << ", " << a.z
                                         << "), expected (" << b.x << ", " << b.y << ", " << b.z
                                         << ")";
}

inline std::string at_key(std::size_t trial, std::size_t key, double frame) {
    std::ostringstream s;
    s << "trial " << trial << ", key " << key << " (frame " << frame << ")";
    return s.str();
}

}  // namespace qbtest
