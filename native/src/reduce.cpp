#include "quatbezier/reduce.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "quatbezier/errors.hpp"
#include "quatbezier/parallel.hpp"

namespace quatbezier {

ChannelLayout parse_layout(const std::string& kind, const std::string& order) {
    std::string k;
    for (char c : kind) k += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    ChannelLayout out;
    if (k == "quaternion") {
        out.kind = ChannelLayout::Quaternion;
    } else if (k == "axis_angle") {
        out.kind = ChannelLayout::AxisAngle;
    } else if (k == "euler") {
        out.kind = ChannelLayout::Euler;
        bool seen[3] = {false, false, false};
        bool ok = order.size() == 3;
        for (std::size_t i = 0; ok && i < 3; ++i) {
            const int axis = std::toupper(static_cast<unsigned char>(order[i])) - 'X';
            ok = axis >= 0 && axis < 3 && !seen[axis];
            if (ok) {
                seen[axis] = true;
                out.axes[i] = axis;
            }
        }
        if (!ok) {
            throw InputError("unknown Euler order '" + order +
                             "': expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX");
        }
    } else {
        throw InputError("unknown channel kind '" + kind +
                         "': expected 'quaternion', 'euler' or 'axis_angle'");
    }
    return out;
}

Quat<double> channels_to_quat(const ChannelLayout& layout, const double* v) {
    switch (layout.kind) {
        case ChannelLayout::Quaternion: {
            const Quat<double> q = quat_wxyz(v[0], v[1], v[2], v[3]);
            const double n = norm4(q);
            return n > 0 ? q * (1.0 / n) : identity<double>();
        }
        case ChannelLayout::Euler: {
            // Blender: the first axis of the order is applied first, q = q3 q2 q1.
            Quat<double> q = identity<double>();
            for (int axis : layout.axes) {
                const double h = 0.5 * v[axis];
                double xyz[3] = {0, 0, 0};
                xyz[axis] = std::sin(h);
                q = quat_wxyz(std::cos(h), xyz[0], xyz[1], xyz[2]) * q;
            }
            return q;
        }
        case ChannelLayout::AxisAngle: {
            const double n = std::sqrt(v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
            if (!(n > 0)) return identity<double>();
            const double h = 0.5 * v[0], s = std::sin(h) / n;
            return quat_wxyz(std::cos(h), s * v[1], s * v[2], s * v[3]);
        }
    }
    return identity<double>();
}

namespace {

// Rotation angle between unit quaternions a and b is 4 atan2(c, sqrt(4 - c^2))
// with c = min(|a - b|, |a + b|), the chord; compare chords, convert once.
double chord(const Quat<double>& a, const Quat<double>& b) {
    const double d = dot4(a, b);
    const Quat<double> diff = d < 0 ? a + b : a - b;
    return norm4(diff);
}

double chord_to_angle(double c) { return 4.0 * std::atan2(c, std::sqrt(std::max(0.0, 4.0 - c * c))); }

double angle_to_chord(double a) { return a >= 2.0 * kPi<double>() ? 2.0 : 2.0 * std::sin(0.25 * a); }

// A candidate gap this many spacings long is surely a unit mistake (and would
// need gigabytes of samples).
constexpr double kMaxSamplesPerGap = 1e7;

struct Problem {
    const ChannelLayout& layout;
    std::size_t c;                      // channels
    const double *f, *v, *sl, *sr;      // candidates
    std::vector<double> x;              // samples: each candidate, then the inside of its gap
    std::vector<std::size_t> first;     // first[k]: index in x of candidate k
    std::vector<Quat<double>> truth;    // the curve at x

    // Largest chord of the Hermite from candidate i to j over the samples
    // strictly between them; stops (returning > limit) at the first above limit.
    double worst(std::size_t i, std::size_t j, double limit) const {
        const double x0 = f[i], h = f[j] - f[i];
        double y[4], best = 0;
        for (std::size_t s = first[i] + 1; s < first[j]; ++s) {
            const double u = (x[s] - x0) / h, u2 = u * u, u3 = u2 * u;
            const double a = 2 * u3 - 3 * u2 + 1, b = (u3 - 2 * u2 + u) * h;
            const double d = -2 * u3 + 3 * u2, e = (u3 - u2) * h;
            for (std::size_t k = 0; k < c; ++k) {
                y[k] = a * v[i * c + k] + b * sr[i * c + k] + d * v[j * c + k] + e * sl[j * c + k];
            }
            const double ch = chord(channels_to_quat(layout, y), truth[s]);
            if (!(ch <= limit)) return std::isnan(ch) ? std::numeric_limits<double>::infinity() : ch;
            best = std::max(best, ch);
        }
        return best;
    }

    // Greedy over the stretch [a, b] (both kept): kept indices after a, and the largest chord.
    double stretch(std::size_t a, std::size_t b, double limit, std::vector<std::size_t>& kept) const {
        double worst_kept = 0;
        std::size_t i = a, reach = 2;
        while (i < b) {
            std::size_t lo = i + 1;  // a single gap is always accepted
            double lo_chord = -1;    // measured once an end is chosen, if that is lo = i + 1
            std::size_t hi = b + 1;  // first end known to fail (b + 1: none yet)
            std::size_t probe = std::min(i + std::max<std::size_t>(reach, 2), b);
            while (probe > lo) {    // widen while ends pass
                const double ch = worst(i, probe, limit);
                if (ch <= limit) {
                    lo = probe, lo_chord = ch;
                    if (probe == b) break;
                    probe = std::min(i + 2 * (probe - i), b);
                } else {
                    hi = probe;
                    break;
                }
            }
            while (hi <= b && hi - lo > 1) {  // then bisect between the last pass and the first fail
                const std::size_t mid = lo + (hi - lo) / 2;
                const double ch = worst(i, mid, limit);
                if (ch <= limit) {
                    lo = mid, lo_chord = ch;
                } else {
                    hi = mid;
                }
            }
            if (lo_chord < 0) lo_chord = worst(i, lo, std::numeric_limits<double>::infinity());
            kept.push_back(lo);
            worst_kept = std::max(worst_kept, lo_chord);
            reach = lo - i;
            i = lo;
        }
        return worst_kept;
    }
};

}  // namespace

Reduction reduce_keys(const Curve& curve, const ChannelLayout& layout, const double* frames,
                      const double* values, const double* slopes_left, const double* slopes_right,
                      const std::uint8_t* forced, std::size_t m, double tolerance, double spacing,
                      unsigned threads) {
    if (m == 0) throw InputError("no candidate keys: frames is empty");
    if (!(std::isfinite(tolerance) && tolerance > 0)) {
        throw InputError("tolerance must be a positive angle in radians, got " + format_number(tolerance));
    }
    if (!(std::isfinite(spacing) && spacing > 0)) {
        throw InputError("spacing must be a positive number of frames, got " + format_number(spacing));
    }
    const std::size_t c = layout.channels();
    validate_finite(frames, m, "frames");
    validate_finite(values, m * c, "values");
    validate_finite(slopes_left, m * c, "slopes_left");
    validate_finite(slopes_right, m * c, "slopes_right");
    for (std::size_t k = 1; k < m; ++k) {
        if (!(frames[k] > frames[k - 1])) {
            throw InputError("frames must be strictly increasing: frames[" + std::to_string(k) + "] = " +
                             format_number(frames[k]) + " is not after frames[" + std::to_string(k - 1) +
                             "] = " + format_number(frames[k - 1]));
        }
    }

    Problem p{layout, c, frames, values, slopes_left, slopes_right, {}, {}, {}};
    p.first.resize(m);
    for (std::size_t k = 0; k < m; ++k) {
        p.first[k] = p.x.size();
        p.x.push_back(frames[k]);
        if (k + 1 == m) break;
        const double gap = frames[k + 1] - frames[k];
        const double count = std::ceil(gap / spacing);
        if (!(count <= kMaxSamplesPerGap)) {
            throw InputError("frames[" + std::to_string(k) + "] to frames[" + std::to_string(k + 1) + "] is " +
                             format_number(gap) + " frames: more than " +
                             std::to_string(static_cast<long>(kMaxSamplesPerGap)) + " samples " +
                             format_number(spacing) + " frames apart");
        }
        const auto pieces = static_cast<std::size_t>(std::max(1.0, count));
        for (std::size_t j = 1; j < pieces; ++j) {
            p.x.push_back(frames[k] + gap * (static_cast<double>(j) / static_cast<double>(pieces)));
        }
    }
    {
        std::vector<double> q(4 * p.x.size());
        curve.evaluate(p.x.data(), p.x.size(), q.data(), threads);
        p.truth.resize(p.x.size());
        for (std::size_t s = 0; s < p.x.size(); ++s) p.truth[s] = load_wxyz<double>(&q[4 * s]);
    }

    // Stretches between consecutive forced candidates are independent.
    std::vector<std::size_t> ends{0};
    for (std::size_t k = 1; k + 1 < m; ++k) {
        if (forced[k]) ends.push_back(k);
    }
    if (m > 1) ends.push_back(m - 1);
    const std::size_t n = ends.size() - 1;
    std::vector<std::vector<std::size_t>> kept(n);
    std::vector<double> worst(n, 0.0);
    const double limit = angle_to_chord(tolerance);
    parallel_for(n, 1, threads, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t s = lo; s < hi; ++s) worst[s] = p.stretch(ends[s], ends[s + 1], limit, kept[s]);
    });

    Reduction out;
    out.kept.push_back(0);
    for (std::size_t s = 0; s < n; ++s) {
        out.kept.insert(out.kept.end(), kept[s].begin(), kept[s].end());
        out.max_error = std::max(out.max_error, chord_to_angle(worst[s]));
    }
    return out;
}

}  // namespace quatbezier
