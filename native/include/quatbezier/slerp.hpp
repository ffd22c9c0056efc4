// Robust spherical linear interpolation (Shoemake 1985; docs/MATH.md,
// "slerp"), in three forms:
//   - slerp():        the great arc from p to r, evaluated at u;
//   - Arc:            the same with the angle and direction precomputed, for
//                     arcs whose end points are fixed (evaluated many times);
//   - slerp_jet():    value and derivative when p, r and u all move (forward-
//                     mode differentiation, used for exact angular velocity).
//
// All take unit 4-vectors and follow the great arc from p to r: they do NOT
// take the short way (callers make keys continuous first, MATH.md). u outside
// [0, 1] continues along the same great circle.
//
// Formulation. With theta the angle between p and r and e the unit tangent at
// p pointing to r,  slerp(p, r, u) = cos(u theta) p + sin(u theta) e,  which is
// sin((1-u)theta)/sin(theta) p + sin(u theta)/sin(theta) r written without the
// division by sin(theta). theta = 2 atan2(|p - r|, |p + r|) keeps every digit
// near 0 (acos of the dot product loses half of them, MATH.md); e is the
// normalised r - (p.r) p, whose rounding error (~eps/theta) is multiplied by
// sin(u theta) ~ u theta, so the result keeps full precision for tiny arcs.
#pragma once

#include <cmath>
#include <limits>

#include "quatbezier/quat.hpp"

namespace quatbezier {

/// Angle between unit 4-vectors p and r on the 3-sphere, in [0, pi].
template <typename T>
inline T sphere_angle(const Quat<T>& p, const Quat<T>& r) {
    return T(2) * std::atan2(norm4(p - r), norm4(p + r));
}

/// Rotation angle between two orientations (either sign), radians in [0, pi]:
/// 2 acos(|p.r|) computed robustly.
template <typename T>
inline T rotation_angle(const Quat<T>& p, const Quat<T>& r) {
    const Quat<T> rr = dot4(p, r) < T(0) ? -r : r;
    return T(2) * sphere_angle(p, rr);
}

/// The great arc from p to r, precomputed once: theta and tangent e.
template <typename T>
struct Arc {
    Quat<T> p;
    Quat<T> e;  // unit tangent at p towards r; zero when p == r
    T theta;    // sphere angle between p and r, [0, pi]

    Arc() : p(identity<T>()), e(quat_wxyz<T>(0, 0, 0, 0)), theta(0) {}

    Arc(const Quat<T>& p_, const Quat<T>& r) : p(p_) {
        theta = sphere_angle(p_, r);
        const Quat<T> w = r - dot4(p_, r) * p_;
        const T wn = norm4(w);
        if (wn > std::numeric_limits<T>::min()) {
            e = w * (T(1) / wn);
        } else if (theta < kPi<T>() / T(2)) {
            // p == r to the last bit: the arc is a point and any u gives p.
            e = quat_wxyz<T>(0, 0, 0, 0);
            theta = T(0);
        } else {
            // p == -r: every great circle joins them; pick a fixed one so the
            // result stays a unit quaternion (only hostile input gets here).
            e = perpendicular(p_);
            theta = kPi<T>();
        }
    }

    /// Point at parameter u (unit to rounding; not renormalised).
    Quat<T> at(T u) const {
        const T a = u * theta;
        return std::cos(a) * p + std::sin(a) * e;
    }

    /// d/du of at(u).
    Quat<T> derivative(T u) const {
        const T a = u * theta;
        return theta * (std::cos(a) * e - std::sin(a) * p);
    }
};

/// Great-arc slerp of unit 4-vectors, renormalised. No short-way flip.
template <typename T>
inline Quat<T> slerp(const Quat<T>& p, const Quat<T>& r, T u) {
    const Quat<T> s = Arc<T>(p, r).at(u);
    return s * (T(1) / norm4(s));
}

/// A quaternion-valued function of one variable at one point: value v and
/// derivative d (forward-mode automatic differentiation by hand).
template <typename T>
struct QuatJet {
    Quat<T> v;
    Quat<T> d;
};

/// Jet of the unit vector x / |x| given the jet of x.
template <typename T>
inline QuatJet<T> normalized_jet(const Quat<T>& x, const Quat<T>& dx) {
    const T n = norm4(x);
    const Quat<T> v = x * (T(1) / n);
    return {v, (dx - dot4(v, dx) * v) * (T(1) / n)};
}

/// Value and derivative of slerp(p, r, u) when p, r and u depend on a
/// variable s: p = {P, dP/ds}, r = {R, dR/ds}, u with du = du/ds. The value
/// agrees with slerp() to rounding (the chord branch differs by O(theta^3)).
template <typename T>
inline QuatJet<T> slerp_jet(const QuatJet<T>& p, const QuatJet<T>& r, T u, T du) {
    const Quat<T>& P = p.v;
    const Quat<T>& R = r.v;
    const Quat<T> dP = p.d;
    const Quat<T> dR = r.d;

    // theta = 2 atan2(m, n), m = |P - R|, n = |P + R|.
    const Quat<T> dif = P - R, sum = P + R;
    const T m = norm4(dif), n = norm4(sum);
    const Quat<T> w = R - dot4(P, R) * P;
    const T wn = norm4(w);
    // Below this angle the tangent e is rounding noise (error ~eps/theta) while
    // the chord model's error is ~theta^2: cbrt(eps) balances the two (~4e-11
    // relative in double). A derivative needs this; a value does not (there
    // the noise is multiplied by sin(u theta)).
    const T chord_below = std::cbrt(std::numeric_limits<T>::epsilon());
    if (m < chord_below * n || !(wn > std::numeric_limits<T>::min())) {
        if (m <= n) {
            // (Nearly) coincident end points: normalised chord, which equals
            // the arc to O(theta^3) and whose derivative keeps how P and R move.
            const Quat<T> x = (T(1) - u) * P + u * R;
            const Quat<T> dx = (T(1) - u) * dP + u * dR + du * (R - P);
            return normalized_jet(x, dx);
        }
        // Antipodal end points: the fixed fallback circle of Arc.
        const T a = u * kPi<T>();
        const Quat<T> E = perpendicular(P), dE = perpendicular(dP);
        const Quat<T> x = std::cos(a) * P + std::sin(a) * E;
        const Quat<T> dx = std::cos(a) * dP + std::sin(a) * dE +
                           (kPi<T>() * du) * (std::cos(a) * E - std::sin(a) * P);
        return normalized_jet(x, dx);
    }

    const T dm = dot4(dif, dP - dR) / m;
    const T dn = dot4(sum, dP + dR) / n;
    const T theta = T(2) * std::atan2(m, n);
    const T dtheta = T(2) * (n * dm - m * dn) / (m * m + n * n);

    // e = w / |w|, w = R - (P.R) P.
    const T c = dot4(P, R);
    const T dc = dot4(dP, R) + dot4(P, dR);
    const Quat<T> dw = dR - dc * P - c * dP;
    const Quat<T> E = w * (T(1) / wn);
    const Quat<T> dE = (dw - dot4(E, dw) * E) * (T(1) / wn);

    const T a = u * theta;
    const T da = du * theta + u * dtheta;
    const T ca = std::cos(a), sa = std::sin(a);
    const Quat<T> x = ca * P + sa * E;
    const Quat<T> dx = ca * dP + sa * dE + da * (ca * E - sa * P);
    return normalized_jet(x, dx);
}

}  // namespace quatbezier

namespace quatbezier {

/// Slerp between two orientations the short way (MATH.md: "slerp can go the
/// LONG way! Have to go the short way"): both are normalised and q1 is negated
/// when dot(q0, q1) < 0, so the result at u = 1 is q1 or -q1. Inputs must be
/// finite and non-zero (checked by the callers at the boundary).
template <typename T>
inline Quat<T> slerp_short(Quat<T> q0, Quat<T> q1, T u) {
    q0 = normalized(q0);
    q1 = normalized(q1);
    if (dot4(q0, q1) < T(0)) q1 = -q1;
    return slerp(q0, q1, u);
}

}  // namespace quatbezier
