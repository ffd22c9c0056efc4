// Key continuity (MATH.md, "the short way"): q and -q are one orientation, so
// walk the keys in order and negate q[n] when dot(q[n-1], q[n]) < 0. After
// this, consecutive keys are at most 90 degrees apart on the 3-sphere, i.e. at
// most 180 degrees of rotation, and slerp between them takes the short way.
#pragma once

#include <cstddef>

#include "quatbezier/quat.hpp"

namespace quatbezier {

/// Makes q[0..n) continuous in place; q[0] keeps its sign.
template <typename T>
inline void make_continuous(Quat<T>* q, std::size_t n) {
    for (std::size_t i = 1; i < n; ++i) {
        if (dot4(q[i - 1], q[i]) < T(0)) q[i] = -q[i];
    }
}

}  // namespace quatbezier
