// Quaternion basics: the one place that knows how a GLM quaternion is built.
//
// Convention of the whole library (and of Blender, mathutils and the Python
// API): a quaternion is written (w, x, y, z), w the scalar part.
//
// WARNING: GLM's storage order *and* the argument order of its component
// constructor depend on configuration macros (GLM_FORCE_QUAT_DATA_WXYZ in
// 0.9.9, GLM_FORCE_QUAT_DATA_XYZW in 1.0). Never construct a quaternion with
// glm::qua<T>(a, b, c, d) and never reinterpret its memory: build one with
// quat_wxyz() and read it with load/store below, which name every component.
#pragma once

#include <cmath>
#include <cstddef>

#include <glm/gtc/quaternion.hpp>

namespace quatbezier {

template <typename T>
inline T kPi() {
    return T(3.141592653589793238462643383279502884L);
}

template <typename T>
using Quat = glm::qua<T, glm::defaultp>;

template <typename T>
using Vec3 = glm::vec<3, T, glm::defaultp>;

/// The only factory: components given by name, w first.
template <typename T>
inline Quat<T> quat_wxyz(T w, T x, T y, T z) {
    Quat<T> q;
    q.w = w;
    q.x = x;
    q.y = y;
    q.z = z;
    return q;
}

template <typename T>
inline Quat<T> identity() {
    return quat_wxyz<T>(1, 0, 0, 0);
}

/// Reads four consecutive values (w, x, y, z) from a row of an (N, 4) array.
template <typename T, typename S>
inline Quat<T> load_wxyz(const S* row) {
    return quat_wxyz<T>(static_cast<T>(row[0]), static_cast<T>(row[1]),
                        static_cast<T>(row[2]), static_cast<T>(row[3]));
}

/// Writes (w, x, y, z) into a row of an (N, 4) array.
template <typename T, typename S>
inline void store_wxyz(const Quat<T>& q, S* row) {
    row[0] = static_cast<S>(q.w);
    row[1] = static_cast<S>(q.x);
    row[2] = static_cast<S>(q.y);
    row[3] = static_cast<S>(q.z);
}

/// Euclidean 4-vector dot product: cos of the angle on the 3-sphere.
template <typename T>
inline T dot4(const Quat<T>& a, const Quat<T>& b) {
    return a.w * b.w + a.x * b.x + a.y * b.y + a.z * b.z;
}

template <typename T>
inline T norm4(const Quat<T>& a) {
    return std::sqrt(dot4(a, a));
}

/// q / |q|, scaled first so that huge finite components cannot overflow.
template <typename T>
inline Quat<T> normalized(const Quat<T>& q) {
    const T big = std::fmax(std::fmax(std::fabs(q.w), std::fabs(q.x)),
                            std::fmax(std::fabs(q.y), std::fabs(q.z)));
    const Quat<T> s = q * (T(1) / big);
    return s * (T(1) / norm4(s));
}

/// A unit 4-vector orthogonal to q (used where a direction is undefined,
/// e.g. between antipodal points). Linear in q.
template <typename T>
inline Quat<T> perpendicular(const Quat<T>& q) {
    return quat_wxyz<T>(-q.x, q.w, -q.z, q.y);
}

/// Vector part of a quaternion.
template <typename T>
inline Vec3<T> vec_part(const Quat<T>& q) {
    return Vec3<T>(q.x, q.y, q.z);
}

/// Body-frame angular velocity from a unit quaternion and its derivative:
/// dq/dt = 1/2 q (x) (0, w)  =>  w = 2 vec(conj(q) (x) dq/dt).
template <typename T>
inline Vec3<T> body_angular_velocity(const Quat<T>& q, const Quat<T>& dq_dt) {
    return T(2) * vec_part(glm::conjugate(q) * dq_dt);
}

template <typename T>
inline bool all_finite(const Quat<T>& q) {
    return std::isfinite(q.w) && std::isfinite(q.x) && std::isfinite(q.y) &&
           std::isfinite(q.z);
}

}  // namespace quatbezier
