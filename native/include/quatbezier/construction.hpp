// The seed's Double/Bisect construction of spherical Bezier control points
// (Shoemake 1985, "Animating rotation with quaternion curves"; the seed's
// "Bezier Interpolation on 4D Sphere"), generalised to non-uniform key times
// as in MATH.md.
//
// Key n gets an outgoing control point a_n and an incoming one b_n; segment n
// is the spherical cubic q_n, a_n, b_{n+1}, q_{n+1} (see de_casteljau.hpp).
// With dm = t_n - t_{n-1}, dp = t_{n+1} - t_n, h = (dm + dp)/2:
//   q-_n = q_n exp(-log(q_{n-1}^-1 q_n) h/dm),  q+_n = q_n exp(log(q_n^-1 q_{n+1}) h/dp)
//   a'_n = Bisect(Double(q-_n, q_n), q+_n),      T_n = log(q_n^-1 a'_n)
//   a_n  = q_n exp(T_n dp/(3h)),                 b_n = q_n exp(-T_n dm/(3h))
// Both one-sided angular velocities at key n are T_n / h (C1 in time), and a
// rotation at constant angular velocity is reproduced exactly. At the ends the
// missing neighbour is the mirror image of the other one (Double), at the
// mirrored time, which gives a_0 = slerp(q_0, q_1, 1/3), b_N = slerp(q_N, q_{N-1}, 1/3).
#pragma once

#include <cstddef>
#include <limits>

#include "quatbezier/logexp.hpp"
#include "quatbezier/quat.hpp"

namespace quatbezier {

/// Double(p, q) = 2 (p.q) q - p: p reflected through q along their great arc.
template <typename T>
inline Quat<T> Double(const Quat<T>& p, const Quat<T>& q) {
    return (T(2) * dot4(p, q)) * q - p;
}

/// Bisect(p, q) = (p + q)/|p + q|: the midpoint of the arc. Returns false
/// (and leaves out alone) when p and q are antipodal and no midpoint exists.
template <typename T>
inline bool Bisect(const Quat<T>& p, const Quat<T>& q, Quat<T>& out) {
    const Quat<T> s = p + q;
    const T n = norm4(s);
    if (!(n > T(64) * std::numeric_limits<T>::epsilon())) return false;
    out = s * (T(1) / n);
    return true;
}

/// Neighbours of key i: previous and next key with their time distances,
/// mirrored at the ends. Requires n >= 2.
template <typename T>
struct Neighbours {
    Quat<T> prev, next;
    T dm, dp;
};

template <typename T>
inline Neighbours<T> neighbours(const T* t, const Quat<T>* q, std::size_t n, std::size_t i) {
    Neighbours<T> nb;
    if (i == 0) {
        nb.dp = t[1] - t[0];
        nb.next = q[1];
        nb.dm = nb.dp;
        nb.prev = Double(q[1], q[0]);
    } else if (i == n - 1) {
        nb.dm = t[i] - t[i - 1];
        nb.prev = q[i - 1];
        nb.dp = nb.dm;
        nb.next = Double(q[i - 1], q[i]);
    } else {
        nb.dm = t[i] - t[i - 1];
        nb.dp = t[i + 1] - t[i];
        nb.prev = q[i - 1];
        nb.next = q[i + 1];
    }
    return nb;
}

/// Control points a_i, b_i of key i. q must be unit and continuous, t
/// strictly increasing, n >= 2.
template <typename T>
inline void bezier_control_point(const T* t, const Quat<T>* q, std::size_t n, std::size_t i,
                                 Quat<T>& a, Quat<T>& b) {
    const Neighbours<T> nb = neighbours(t, q, n, i);
    const Quat<T>& qi = q[i];
    const T h = (nb.dm + nb.dp) / T(2);
    const Vec3<T> lm = log_rotvec(glm::conjugate(nb.prev) * qi);  // step n-1 -> n
    const Vec3<T> lp = log_rotvec(glm::conjugate(qi) * nb.next);  // step n -> n+1
    const Quat<T> q_minus = qi * exp_rotvec(lm * (-h / nb.dm));
    const Quat<T> q_plus = qi * exp_rotvec(lp * (h / nb.dp));
    Quat<T> a_prime;
    Vec3<T> tangent;  // T_n
    if (Bisect(Double(q_minus, qi), q_plus, a_prime)) {
        tangent = log_rotvec(glm::conjugate(qi) * a_prime);
    } else {
        // Both moved neighbours land on opposite points (only when the keys
        // turn by a full revolution over h): average in the tangent space.
        tangent = (lm * (h / nb.dm) + lp * (h / nb.dp)) * T(0.5);
    }
    a = qi * exp_rotvec(tangent * (nb.dp / (T(3) * h)));
    b = qi * exp_rotvec(tangent * (-nb.dm / (T(3) * h)));
}

/// All control points. With one key, a_0 = b_0 = q_0.
template <typename T>
inline void bezier_control_points(const T* t, const Quat<T>* q, std::size_t n, Quat<T>* a,
                                  Quat<T>* b) {
    if (n == 1) {
        a[0] = b[0] = q[0];
        return;
    }
    for (std::size_t i = 0; i < n; ++i) bezier_control_point(t, q, n, i, a[i], b[i]);
}

}  // namespace quatbezier
