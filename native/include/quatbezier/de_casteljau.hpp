// De Casteljau evaluation of a spherical cubic with slerp (Shoemake 1985;
// docs/MATH.md, "Spherical Bezier"):
//   p1 = slerp(Q0, Q1, u)   p2 = slerp(Q1, Q2, u)   p3 = slerp(Q2, Q3, u)
//   p12 = slerp(p1, p2, u)  p23 = slerp(p2, p3, u)
//   p = slerp(p12, p23, u)
// The first three arcs have fixed end points: SphericalCubic precomputes them
// once, so each sample costs three sin/cos pairs plus three full slerps.
#pragma once

#include "quatbezier/slerp.hpp"

namespace quatbezier {

template <typename T>
struct SphericalCubic {
    Arc<T> a01, a12, a23;

    SphericalCubic() = default;
    SphericalCubic(const Quat<T>& q0, const Quat<T>& q1, const Quat<T>& q2, const Quat<T>& q3)
        : a01(q0, q1), a12(q1, q2), a23(q2, q3) {}

    /// Point at u in [0, 1], unit norm.
    Quat<T> at(T u) const {
        const Quat<T> p1 = a01.at(u), p2 = a12.at(u), p3 = a23.at(u);
        const Quat<T> p12 = Arc<T>(p1, p2).at(u);
        const Quat<T> p23 = Arc<T>(p2, p3).at(u);
        const Quat<T> p = Arc<T>(p12, p23).at(u);
        return p * (T(1) / norm4(p));
    }

    /// Point and derivative d/du, exact (forward-mode through every slerp).
    QuatJet<T> jet(T u) const {
        const QuatJet<T> p1{a01.at(u), a01.derivative(u)};
        const QuatJet<T> p2{a12.at(u), a12.derivative(u)};
        const QuatJet<T> p3{a23.at(u), a23.derivative(u)};
        const QuatJet<T> p12 = slerp_jet(p1, p2, u, T(1));
        const QuatJet<T> p23 = slerp_jet(p2, p3, u, T(1));
        return slerp_jet(p12, p23, u, T(1));
    }
};

}  // namespace quatbezier
