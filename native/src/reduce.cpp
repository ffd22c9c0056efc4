#include "quatbezier/reduce.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "quatbezier/errors.hpp"
#include "quatbezier/parallel.hpp"

namespace quatbezier {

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

// Fitting one segment: Blender's cubic from key i to key j, channel k, is
// y(u) = A(u) v_i + B(u) a + D(u) v_j + E(u) b, u = (x - f_i) / h, with the
// Hermite basis A, B, D, E and a = h s_i (leaving slope), b = h s_j (arriving).
// a, b minimise the squared channel residuals over the samples in between:
// the 2x2 normal equations, solved per channel. Metric says how far a row of
// channel values is from the truth at a sample: a chord between rotations
// (RotationMetric) or a Euclidean distance (VectorMetric, locations).
struct RotationMetric {
    const ChannelLayout& layout;
    const double* q;  // the truth, unit quaternions (w, x, y, z) per sample
    double operator()(const double* row, std::size_t s) const {
        return chord(channels_to_quat(layout, row), load_wxyz<double>(&q[4 * s]));
    }
};

struct VectorMetric {
    std::size_t c;
    const double* y;  // the truth, c channel values per sample
    double operator()(const double* row, std::size_t s) const {
        double d = 0;
        for (std::size_t k = 0; k < c; ++k) d += (row[k] - y[s * c + k]) * (row[k] - y[s * c + k]);
        return std::sqrt(d);
    }
};

template <class Metric>
struct Fit {
    std::size_t c;
    const double *f, *v;             // candidates
    const double *x, *y;             // samples and their channel values
    std::vector<std::size_t> first;  // first[k]: index in x of candidate k
    Metric metric;

    // The least-squares slopes of segment (i, j) into a[c], b[c] (no sample inside: the straight line).
    void slopes(std::size_t i, std::size_t j, double* a, double* b) const {
        const double x0 = f[i], h = f[j] - f[i];
        const std::size_t s0 = first[i] + 1, s1 = first[j];
        double bb = 0, be = 0, ee = 0;
        for (std::size_t s = s0; s < s1; ++s) {
            const double u = (x[s] - x0) / h, u2 = u * u, u3 = u2 * u;
            const double B = u3 - 2 * u2 + u, E = u3 - u2;
            bb += B * B, be += B * E, ee += E * E;
        }
        const double det = bb * ee - be * be;
        for (std::size_t k = 0; k < c; ++k) a[k] = b[k] = v[j * c + k] - v[i * c + k];
        if (s1 > s0 && det > 1e-12 * (bb * ee + 1e-300)) {
            double rb[4] = {0, 0, 0, 0}, re[4] = {0, 0, 0, 0};
            for (std::size_t s = s0; s < s1; ++s) {
                const double u = (x[s] - x0) / h, u2 = u * u, u3 = u2 * u;
                const double A = 2 * u3 - 3 * u2 + 1, B = u3 - 2 * u2 + u, D = -2 * u3 + 3 * u2, E = u3 - u2;
                for (std::size_t k = 0; k < c; ++k) {
                    const double r = y[s * c + k] - A * v[i * c + k] - D * v[j * c + k];
                    rb[k] += B * r, re[k] += E * r;
                }
            }
            for (std::size_t k = 0; k < c; ++k) {
                a[k] = (ee * rb[k] - be * re[k]) / det;
                b[k] = (bb * re[k] - be * rb[k]) / det;
            }
        }
    }

    // Fits segment (i, j) into a[c], b[c]; the largest metric over the samples
    // strictly between (returning early, > limit, at the first above limit).
    double check(std::size_t i, std::size_t j, double limit, double* a, double* b) const {
        slopes(i, j, a, b);
        const double x0 = f[i], h = f[j] - f[i];
        double worst = 0, row[4];
        for (std::size_t s = first[i] + 1; s < first[j]; ++s) {
            const double u = (x[s] - x0) / h, u2 = u * u, u3 = u2 * u;
            const double A = 2 * u3 - 3 * u2 + 1, B = u3 - 2 * u2 + u, D = -2 * u3 + 3 * u2, E = u3 - u2;
            for (std::size_t k = 0; k < c; ++k) row[k] = A * v[i * c + k] + B * a[k] + D * v[j * c + k] + E * b[k];
            const double e = metric(row, s);
            if (!(e <= limit)) return std::isnan(e) ? std::numeric_limits<double>::infinity() : e;
            worst = std::max(worst, e);
        }
        return worst;
    }

    // The kept segment (i, j): its slopes into rows i (leaving) and j (arriving); its largest metric.
    double keep(std::size_t i, std::size_t j, double* sl, double* sr) const {
        double a[4], b[4];
        const double e = check(i, j, std::numeric_limits<double>::infinity(), a, b);
        const double h = f[j] - f[i];
        for (std::size_t k = 0; k < c; ++k) {
            sr[i * c + k] = a[k] / h;
            sl[j * c + k] = b[k] / h;
        }
        return e;
    }

    // The largest metric over the samples strictly inside the kept segments,
    // with the slopes as kept (rows sr leaving, sl arriving), and its frame.
    std::pair<double, double> worst_over(const std::vector<std::size_t>& kept, const double* sl,
                                         const double* sr) const {
        double worst = 0, at = f[kept.front()], row[4];
        for (std::size_t n = 0; n + 1 < kept.size(); ++n) {
            const std::size_t i = kept[n], j = kept[n + 1];
            const double x0 = f[i], h = f[j] - f[i];
            for (std::size_t s = first[i] + 1; s < first[j]; ++s) {
                const double u = (x[s] - x0) / h, u2 = u * u, u3 = u2 * u;
                const double A = 2 * u3 - 3 * u2 + 1, B = (u3 - 2 * u2 + u) * h, D = -2 * u3 + 3 * u2,
                             E = (u3 - u2) * h;
                for (std::size_t k = 0; k < c; ++k) {
                    row[k] = A * v[i * c + k] + B * sr[i * c + k] + D * v[j * c + k] + E * sl[j * c + k];
                }
                double e = metric(row, s);
                if (std::isnan(e)) e = std::numeric_limits<double>::infinity();
                if (e > worst) worst = e, at = x[s];
            }
        }
        return {worst, at};
    }

    // The farthest end in (i, hi_key] that passes, from a guess (the previous
    // key's reach): one gap always passes; widened by doubling, then bisected.
    std::size_t reach(std::size_t i, std::size_t hi_key, std::size_t guess, double limit) const {
        double a[4], b[4];
        std::size_t lo = i + 1;       // a single gap is always accepted
        std::size_t hi = hi_key + 1;  // first end known to fail (none yet)
        std::size_t probe = std::min(std::max(guess, lo), hi_key);
        while (probe > lo) {
            if (check(i, probe, limit, a, b) <= limit) {
                lo = probe;
                if (probe == hi_key) break;
                probe = std::min(i + 2 * (probe - i), hi_key);
            } else {
                hi = probe;
                break;
            }
        }
        while (hi <= hi_key && hi - lo > 1) {
            const std::size_t mid = lo + (hi - lo) / 2;
            if (check(i, mid, limit, a, b) <= limit) {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        return lo;
    }

    // Greedy over the stretch [lo_key, hi_key]: kept indices after lo_key, the fitted
    // slopes of each kept segment, and the largest metric.
    double stretch(std::size_t lo_key, std::size_t hi_key, double limit, std::vector<std::size_t>& kept,
                   double* sl, double* sr) const {
        double worst_kept = 0;
        std::size_t i = lo_key, step = 2;
        while (i < hi_key) {
            const std::size_t lo = reach(i, hi_key, i + std::max<std::size_t>(step, 2), limit);
            worst_kept = std::max(worst_kept, keep(i, lo, sl, sr));
            kept.push_back(lo);
            step = lo - i;
            i = lo;
        }
        return worst_kept;
    }

    // Shortest path over the stretch [lo_key, hi_key] (docs/MATH.md "Location
    // in the same pass"): the fewest keys, and of those the path with the most
    // keys on `preferred` candidates. From each candidate every end up to its
    // reach is taken to pass (as the greedy walk takes it); the chosen
    // segments are checked again, and if one fails the greedy walk decides.
    double shortest(std::size_t lo_key, std::size_t hi_key, double limit, const std::uint8_t* preferred,
                    std::vector<std::size_t>& kept, double* sl, double* sr) const {
        const std::size_t n = hi_key - lo_key + 1, none = std::numeric_limits<std::size_t>::max();
        std::vector<std::size_t> keys(n, none), off(n, none), prev(n, 0);
        keys[0] = off[0] = 0;
        std::size_t guess = lo_key + 1;
        for (std::size_t i = lo_key; i < hi_key; ++i) {
            const std::size_t r = reach(i, hi_key, std::max(guess, i + 2), limit);
            guess = r + 1;
            const std::size_t ki = keys[i - lo_key] + 1, oi = off[i - lo_key];
            for (std::size_t j = i + 1; j <= r; ++j) {
                const std::size_t oj = oi + (preferred[j] ? 0 : 1);
                if (ki < keys[j - lo_key] || (ki == keys[j - lo_key] && oj < off[j - lo_key])) {
                    keys[j - lo_key] = ki, off[j - lo_key] = oj, prev[j - lo_key] = i;
                }
            }
        }
        std::vector<std::size_t> path;
        for (std::size_t j = hi_key; j != lo_key; j = prev[j - lo_key]) path.push_back(j);
        std::reverse(path.begin(), path.end());
        double a[4], b[4];
        for (std::size_t k = 0, i = lo_key; k < path.size(); i = path[k++]) {
            if (path[k] > i + 1 && !(check(i, path[k], limit, a, b) <= limit)) {
                return stretch(lo_key, hi_key, limit, kept, sl, sr);
            }
        }
        double worst = 0;
        for (std::size_t k = 0, i = lo_key; k < path.size(); i = path[k++]) worst = std::max(worst, keep(i, path[k], sl, sr));
        kept.insert(kept.end(), path.begin(), path.end());
        return worst;
    }
};

void check_increasing(const double* x, std::size_t n, const char* name) {
    for (std::size_t k = 1; k < n; ++k) {
        if (!(x[k] > x[k - 1])) {
            throw InputError(std::string(name) + " must be strictly increasing: " + name + "[" + std::to_string(k) +
                             "] = " + format_number(x[k]) + " is not after " + name + "[" + std::to_string(k - 1) +
                             "] = " + format_number(x[k - 1]));
        }
    }
}

// first[k]: the index of candidate k's frame among the samples (all must be there).
std::vector<std::size_t> sample_index(const double* frames, std::size_t m, const double* samples, std::size_t n) {
    std::vector<std::size_t> first(m);
    for (std::size_t k = 0, s = 0; k < m; ++k) {
        while (s < n && samples[s] < frames[k]) ++s;
        if (s == n || samples[s] != frames[k]) {
            throw InputError("frames[" + std::to_string(k) + "] = " + format_number(frames[k]) +
                             " is not one of the samples: the samples must hold every candidate frame");
        }
        first[k] = s;
    }
    return first;
}

// Stretches between consecutive forced candidates (and the ends) are independent:
// run(lo, hi, kept) walks one; the kept indices in order, and the largest metric.
template <class Walk>
std::pair<std::vector<std::size_t>, double> by_stretches(const std::uint8_t* forced, std::size_t m, unsigned threads,
                                                         Walk walk) {
    std::vector<std::size_t> ends{0};
    for (std::size_t k = 1; k + 1 < m; ++k) {
        if (forced[k]) ends.push_back(k);
    }
    if (m > 1) ends.push_back(m - 1);
    const std::size_t stretches = ends.size() - 1;
    std::vector<std::vector<std::size_t>> kept(stretches);
    std::vector<double> worst(stretches, 0.0);
    parallel_for(stretches, 1, threads, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t s = lo; s < hi; ++s) worst[s] = walk(ends[s], ends[s + 1], kept[s]);
    });
    std::vector<std::size_t> out{0};
    double w = 0;
    for (std::size_t s = 0; s < stretches; ++s) {
        out.insert(out.end(), kept[s].begin(), kept[s].end());
        w = std::max(w, worst[s]);
    }
    return {out, w};
}

// The ends: no segment beyond them, so one slope on both sides.
void mirror_end_slopes(FittedReduction& out, std::size_t m, std::size_t c) {
    for (std::size_t k = 0; k < c && m > 1; ++k) {
        out.slopes_left[k] = out.slopes_right[k];
        out.slopes_right[(m - 1) * c + k] = out.slopes_left[(m - 1) * c + k];
    }
}

// The fitted reduction over every stretch between forced keys: walk(lo, hi,
// kept, sl, sr) chooses and fits one stretch; then the kept segments are
// measured once more with their final slopes. max_error is in the metric's
// own units (the caller converts a chord to an angle).
template <class Metric, class Walk>
FittedReduction fitted(const Fit<Metric>& fit, std::size_t m, std::size_t c, const std::uint8_t* forced,
                       unsigned threads, Walk walk) {
    FittedReduction out;
    out.slopes_left.assign(m * c, 0.0);
    out.slopes_right.assign(m * c, 0.0);
    // stretches write disjoint rows of the slopes (a shared forced key: its
    // arriving slope from one stretch, its leaving slope from the next)
    auto [kept, worst] = by_stretches(forced, m, threads, [&](std::size_t lo, std::size_t hi, auto& k) {
        return walk(lo, hi, k, out.slopes_left.data(), out.slopes_right.data());
    });
    out.kept = std::move(kept);
    const auto [measured, at] = fit.worst_over(out.kept, out.slopes_left.data(), out.slopes_right.data());
    out.max_error = std::max(worst, measured);
    out.worst_frame = at;
    mirror_end_slopes(out, m, c);
    return out;
}

}  // namespace

FittedReduction fit_keys(const ChannelLayout& layout, const double* frames, const double* values, std::size_t m,
                         const double* samples, const double* sample_quats, const double* sample_values,
                         std::size_t n, const std::uint8_t* forced, double tolerance, unsigned threads) {
    if (m == 0) throw InputError("no candidate keys: frames is empty");
    if (!(std::isfinite(tolerance) && tolerance > 0)) {
        throw InputError("tolerance must be a positive angle in radians, got " + format_number(tolerance));
    }
    const std::size_t c = layout.channels();
    validate_finite(frames, m, "frames");
    validate_finite(values, m * c, "values");
    validate_finite(samples, n, "samples");
    validate_finite(sample_quats, 4 * n, "sample_quats");
    validate_finite(sample_values, n * c, "sample_values");
    check_increasing(frames, m, "frames");
    check_increasing(samples, n, "samples");
    const Fit<RotationMetric> fit{c, frames, values, samples, sample_values, sample_index(frames, m, samples, n),
                                  RotationMetric{layout, sample_quats}};
    const double limit = angle_to_chord(tolerance);
    FittedReduction out = fitted(fit, m, c, forced, threads, [&](auto lo, auto hi, auto& k, double* sl, double* sr) {
        return fit.stretch(lo, hi, limit, k, sl, sr);
    });
    out.max_error = chord_to_angle(out.max_error);
    return out;
}

FittedReduction fit_vector_keys(std::size_t c, const double* frames, const double* values, std::size_t m,
                                const double* samples, const double* sample_values, std::size_t n,
                                const std::uint8_t* forced, const std::uint8_t* preferred, double tolerance,
                                unsigned threads) {
    if (m == 0) throw InputError("no candidate keys: frames is empty");
    if (c == 0 || c > 4) throw InputError("values must have 1 to 4 channels, got " + std::to_string(c));
    if (!(std::isfinite(tolerance) && tolerance > 0)) {
        throw InputError("tolerance must be a positive distance, got " + format_number(tolerance));
    }
    validate_finite(frames, m, "frames");
    validate_finite(values, m * c, "values");
    validate_finite(samples, n, "samples");
    validate_finite(sample_values, n * c, "sample_values");
    check_increasing(frames, m, "frames");
    check_increasing(samples, n, "samples");
    const Fit<VectorMetric> fit{c, frames, values, samples, sample_values, sample_index(frames, m, samples, n),
                                VectorMetric{c, sample_values}};
    return fitted(fit, m, c, forced, threads, [&](auto lo, auto hi, auto& k, double* sl, double* sr) {
        return fit.shortest(lo, hi, tolerance, preferred, k, sl, sr);
    });
}

void midgap_errors(const Curve& curve, const ChannelLayout& layout, const double* frames, const double* values,
                   const double* slopes_left, const double* slopes_right, std::size_t m, double* out,
                   unsigned threads) {
    if (m < 2) return;
    const std::size_t gaps = m - 1, c = layout.channels();
    std::vector<double> mids(gaps), truth(4 * gaps);
    for (std::size_t i = 0; i < gaps; ++i) mids[i] = 0.5 * (frames[i] + frames[i + 1]);
    curve.evaluate(mids.data(), gaps, truth.data(), threads);
    parallel_for(gaps, 4096, threads, [&](std::size_t lo, std::size_t hi) {
        double y[4];
        for (std::size_t i = lo; i < hi; ++i) {
            const std::size_t j = i + 1;
            const double h = frames[j] - frames[i];
            for (std::size_t k = 0; k < c; ++k) {
                y[k] = 0.5 * (values[i * c + k] + values[j * c + k]) +
                       h * (slopes_right[i * c + k] - slopes_left[j * c + k]) / 8.0;
            }
            out[i] = chord_to_angle(chord(channels_to_quat(layout, y), load_wxyz<double>(&truth[4 * i])));
        }
    });
}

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
    check_increasing(frames, m, "frames");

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

    const double limit = angle_to_chord(tolerance);
    auto [kept, worst] = by_stretches(forced, m, threads, [&](std::size_t lo, std::size_t hi, auto& k) {
        return p.stretch(lo, hi, limit, k);
    });
    Reduction out;
    out.kept = std::move(kept);
    out.max_error = chord_to_angle(worst);
    return out;
}

}  // namespace quatbezier
