// Shoemake's Double/Bisect construction of spherical Bezier control points
// (Shoemake 1985, "Animating rotation with quaternion curves", SIGGRAPH),
// generalised to non-uniform key times, to run ends and to prescribed
// velocities as in docs/MATH.md ("Spherical Bezier", "Ends").
//
// Key n gets an outgoing control point a_n and an incoming one b_n; segment n
// is the spherical cubic q_n, a_n, b_{n+1}, q_{n+1} (see de_casteljau.hpp).
// With dm = t_n - t_{n-1}, dp = t_{n+1} - t_n, h = (dm + dp)/2:
//   q-_n = q_n exp(-log(q_{n-1}^-1 q_n) h/dm),  q+_n = q_n exp(log(q_n^-1 q_{n+1}) h/dp)
//   a'_n = Bisect(Double(q-_n, q_n), q+_n),      T_n = log(q_n^-1 a'_n)
// and the key's angular velocity is w_n = T_n / h (radians per frame, body
// frame) on both sides, so that
//   a_n = q_n exp(w_n dp/3),                     b_n = q_n exp(-w_n dm/3)
// (the Bezier derivative at an end is 3 log(q_n^-1 a_n)/dp). A rotation at
// constant angular velocity is reproduced exactly whatever the key times.
//
// A key with a neighbour on one side only ends a run (the first and last key,
// and keys next to a constant segment). There the NATURAL rule mirrors the
// other neighbour (Double, at the mirrored time), which gives
// a_0 = slerp(q_0, q_1, 1/3): the curve is moving; the EASE rule gives w = 0,
// a_0 = q_0: the curve starts (or ends) at rest. A prescribed velocity on
// either side of a key replaces the rule on that side.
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

/// The rule at a run end: mirror the missing neighbour (NATURAL) or stop (EASE).
enum class Ends { Natural, Ease };

/// Neighbours of a key with their time distances; where one side is missing
/// (a run end), the mirror image of the other one at the mirrored time.
template <typename T>
struct Neighbours {
    Quat<T> prev, next;
    T dm, dp;
};

/// prev / next: the neighbouring keys, nullptr where missing (at least one
/// is given); dm, dp: their time distances (a missing side's is ignored).
template <typename T>
inline Neighbours<T> neighbours(const Quat<T>* prev, const Quat<T>& q, const Quat<T>* next, T dm, T dp) {
    Neighbours<T> nb;
    if (prev && next) {
        nb.prev = *prev, nb.next = *next, nb.dm = dm, nb.dp = dp;
    } else if (next) {
        nb.next = *next, nb.dp = dp, nb.dm = dp, nb.prev = Double(*next, q);
    } else {
        nb.prev = *prev, nb.dm = dm, nb.dp = dm, nb.next = Double(*prev, q);
    }
    return nb;
}

/// The Double/Bisect angular velocity w_n = T_n / h of key q between its
/// neighbours (radians per frame, body frame). q unit, neighbours continuous.
template <typename T>
inline Vec3<T> bisect_velocity(const Neighbours<T>& nb, const Quat<T>& q) {
    const T h = (nb.dm + nb.dp) / T(2);
    const Vec3<T> lm = log_rotvec(glm::conjugate(nb.prev) * q);  // step n-1 -> n
    const Vec3<T> lp = log_rotvec(glm::conjugate(q) * nb.next);  // step n -> n+1
    const Quat<T> q_minus = q * exp_rotvec(lm * (-h / nb.dm));
    const Quat<T> q_plus = q * exp_rotvec(lp * (h / nb.dp));
    Quat<T> a_prime;
    if (Bisect(Double(q_minus, q), q_plus, a_prime)) return log_rotvec(glm::conjugate(q) * a_prime) / h;
    // Both moved neighbours land on opposite points (only when the keys turn
    // by a full revolution over h): average in the tangent space.
    return (lm / nb.dm + lp / nb.dp) * T(0.5);
}

/// The control points of a key with angular velocity w_left (arriving) and
/// w_right (leaving): b = q exp(-w_left dm/3), a = q exp(w_right dp/3).
template <typename T>
inline void bezier_points(const Quat<T>& q, const Vec3<T>& w_left, const Vec3<T>& w_right, T dm, T dp,
                          Quat<T>& a, Quat<T>& b) {
    a = q * exp_rotvec(w_right * (dp / T(3)));
    b = q * exp_rotvec(w_left * (-dm / T(3)));
}

/// Control points a_i, b_i of every key of an unbroken run with the NATURAL
/// rule at both ends (the classic curve through all keys). q must be unit
/// and continuous, t strictly increasing. With one key, a_0 = b_0 = q_0.
template <typename T>
inline void bezier_control_points(const T* t, const Quat<T>* q, std::size_t n, Quat<T>* a, Quat<T>* b) {
    if (n == 1) {
        a[0] = b[0] = q[0];
        return;
    }
    for (std::size_t i = 0; i < n; ++i) {
        const Quat<T>* prev = i > 0 ? &q[i - 1] : nullptr;
        const Quat<T>* next = i + 1 < n ? &q[i + 1] : nullptr;
        const T dm = i > 0 ? t[i] - t[i - 1] : T(0), dp = i + 1 < n ? t[i + 1] - t[i] : T(0);
        const Neighbours<T> nb = neighbours(prev, q[i], next, dm, dp);
        const Vec3<T> w = bisect_velocity(nb, q[i]);
        bezier_points(q[i], w, w, nb.dm, nb.dp, a[i], b[i]);
    }
}

}  // namespace quatbezier
