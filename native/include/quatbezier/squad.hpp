// Spherical quadrangle interpolation (Shoemake 1987, "Quaternion calculus and
// fast animation"; GLM's squad/intermediate), on continuous keys:
//   squad(u) = slerp(slerp(q_n, q_{n+1}, u), slerp(s_n, s_{n+1}, u), 2u(1-u))
//   s_n = q_n exp(-(log(q_n^-1 q_{n+1}) + log(q_n^-1 q_{n-1})) / 4)
// with the mirror-image neighbour at a run end (NATURAL), so s_0 = q_0 and
// s_N = q_N. Cheaper than the Bezier, but the s_n ignore the key times: the
// curve is C1 only where keys are uniformly spaced; at a key between unequal
// gaps its angular velocity jumps. (GLM's own squad uses mix, which does not
// take the short way; here every slerp follows the continuous keys.)
//
// Velocity at the ends of a segment (docs/MATH.md, "squad"): with
// L_n = log(q_n^-1 q_{n+1}) and dt_n = t_{n+1} - t_n, squad leaves q_n with
// body angular velocity (L_n + 2 log(q_n^-1 s_n)) / dt_n and arrives at
// q_{n+1} with (L_n - 2 log(q_{n+1}^-1 s_{n+1})) / dt_n. A prescribed velocity
// w (EASE: w = 0) on one side of a key therefore takes its own inner point,
//   leaving:  s+_n = q_n exp((w dt_n - L_n) / 2)
//   arriving: s-_n = q_n exp((L_{n-1} - w dt_{n-1}) / 2)
// which is why a segment stores the inner arc s+_n -> s-_{n+1}.
#pragma once

#include <cstddef>

#include "quatbezier/construction.hpp"
#include "quatbezier/logexp.hpp"

namespace quatbezier {

/// The classic inner point s_i between the neighbours nb (mirrored at a run end).
template <typename T>
inline Quat<T> squad_intermediate(const Neighbours<T>& nb, const Quat<T>& q) {
    const Quat<T> inv = glm::conjugate(q);
    const Vec3<T> sum = log_rotvec(inv * nb.next) + log_rotvec(inv * nb.prev);
    return q * exp_rotvec(sum * T(-0.25));
}

/// Inner point for leaving q towards next (gap dt) with velocity w.
template <typename T>
inline Quat<T> squad_leaving(const Quat<T>& q, const Quat<T>& next, T dt, const Vec3<T>& w) {
    const Vec3<T> step = log_rotvec(glm::conjugate(q) * next);
    return q * exp_rotvec((w * dt - step) * T(0.5));
}

/// Inner point for arriving at q from prev (gap dt) with velocity w.
template <typename T>
inline Quat<T> squad_arriving(const Quat<T>& prev, const Quat<T>& q, T dt, const Vec3<T>& w) {
    const Vec3<T> step = log_rotvec(glm::conjugate(prev) * q);
    return q * exp_rotvec((step - w * dt) * T(0.5));
}

}  // namespace quatbezier
