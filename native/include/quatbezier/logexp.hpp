// Logarithm and exponential between unit quaternions and rotation vectors.
//
// Convention (MATH.md): log(q) is the rotation vector, axis times the full
// rotation angle in radians; exp(v) = (cos(|v|/2), sin(|v|/2) v/|v|).
// log is the principal logarithm on the 3-sphere: for q = (w, v) the angle is
// 2 atan2(|v|, w) in [0, 2 pi], so exp(log(q)) == q for every unit q, with no
// short-way flip (continuous keys give w >= 0 wherever MATH.md takes a log).
#pragma once

#include <cmath>

#include "quatbezier/quat.hpp"

namespace quatbezier {

/// Rotation vector of a unit quaternion, radians.
template <typename T>
inline Vec3<T> log_rotvec(const Quat<T>& q) {
    const Vec3<T> v = vec_part(q);
    const T s = glm::length(v);
    const T w = q.w;
    // angle / s with angle = 2 atan2(s, w); near s = 0 (and w > 0) use the
    // series of atan(x)/x = 1 - x^2/3 + x^4/5, x = s/w: the direct quotient
    // would divide two tiny numbers.
    T factor;
    if (w > T(0) && s < T(1e-4) * w) {
        const T x2 = (s / w) * (s / w);
        factor = (T(2) / w) * (T(1) - x2 / T(3) + x2 * x2 / T(5));
    } else if (s > T(0)) {
        factor = T(2) * std::atan2(s, w) / s;
    } else {
        // s == 0 and w <= 0: q = -1, a full turn about an undefined axis.
        return Vec3<T>(T(2) * kPi<T>(), T(0), T(0));
    }
    return factor * v;
}

/// Unit quaternion of a rotation vector (radians).
template <typename T>
inline Quat<T> exp_rotvec(const Vec3<T>& v) {
    const T angle = glm::length(v);
    const T half = angle / T(2);
    // sin(angle/2)/angle -> 1/2 - angle^2/48 + angle^4/3840 near 0.
    T k;
    if (angle < T(1e-4)) {
        const T a2 = angle * angle;
        k = T(0.5) - a2 / T(48) + a2 * a2 / T(3840);
    } else {
        k = std::sin(half) / angle;
    }
    return quat_wxyz<T>(std::cos(half), k * v.x, k * v.y, k * v.z);
}

}  // namespace quatbezier
