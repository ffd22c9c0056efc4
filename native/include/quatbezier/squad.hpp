// Spherical quadrangle interpolation (Shoemake 1987, "Quaternion calculus and
// fast animation"; GLM's squad/intermediate), on continuous keys:
//   squad(u) = slerp(slerp(q_n, q_{n+1}, u), slerp(s_n, s_{n+1}, u), 2u(1-u))
//   s_n = q_n exp(-(log(q_n^-1 q_{n+1}) + log(q_n^-1 q_{n-1})) / 4)
// with the mirror-image neighbour at the ends, so s_0 = q_0 and s_N = q_N.
// Cheaper than the Bezier, but the s_n ignore the key times: the curve is C1
// only where keys are uniformly spaced; at a key between unequal gaps its
// angular velocity jumps. (GLM's own squad uses mix, which does not take the
// short way; here every slerp follows the continuous keys.)
#pragma once

#include <cstddef>

#include "quatbezier/construction.hpp"
#include "quatbezier/logexp.hpp"

namespace quatbezier {

/// Inner control point s_i. q unit and continuous, n >= 2.
template <typename T>
inline Quat<T> squad_intermediate(const T* t, const Quat<T>* q, std::size_t n, std::size_t i) {
    const Neighbours<T> nb = neighbours(t, q, n, i);
    const Quat<T> inv = glm::conjugate(q[i]);
    const Vec3<T> sum = log_rotvec(inv * nb.next) + log_rotvec(inv * nb.prev);
    return q[i] * exp_rotvec(sum * T(-0.25));
}

}  // namespace quatbezier
