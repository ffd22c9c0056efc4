#include "quatbezier/curve.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <limits>

#include "quatbezier/construction.hpp"
#include "quatbezier/continuity.hpp"
#include "quatbezier/errors.hpp"
#include "quatbezier/parallel.hpp"
#include "quatbezier/squad.hpp"

namespace quatbezier {

namespace {

// Samples per thread below which starting a thread costs more than it saves:
// a thread start is ~20-50 us, 2048 Bezier samples ~0.5 ms (a rig of 10,000
// frames per bone was running single-threaded at the former 16384).
constexpr std::size_t kSamplesPerThread = 2048;
// Keys per thread for the construction (a key costs ~1 us).
constexpr std::size_t kKeysPerThread = 4096;
// Forward steps tried before the cursor falls back to a binary search.
constexpr int kWalkSteps = 8;

std::vector<Quat<double>> unit_continuous_keys(const double* quats, std::size_t n) {
    std::vector<Quat<double>> q(n);
    for (std::size_t i = 0; i < n; ++i) {
        q[i] = normalized(load_wxyz<double>(quats + 4 * i));
    }
    make_continuous(q.data(), n);
    return q;
}

std::string lower(const std::string& name) {
    std::string low(name);
    std::transform(low.begin(), low.end(), low.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return low;
}

// Velocity rows: finite, or with a NaN (= "by the rule"); never infinite.
void validate_velocities(const double* rows, std::size_t n, const char* what) {
    if (!rows) return;
    for (std::size_t i = 0; i < n; ++i) {
        const double* r = rows + 3 * i;
        for (int c = 0; c < 3; ++c) {
            if (std::isinf(r[c])) {
                throw InputError(std::string(what) + "[" + std::to_string(i) + "] = (" + format_number(r[0]) +
                                 ", " + format_number(r[1]) + ", " + format_number(r[2]) +
                                 ") is infinite: give a finite angular velocity, or NaN for the rule");
            }
        }
    }
}

bool given_velocity(const double* rows, std::size_t i, Vec3<double>& out) {
    if (!rows) return false;
    const double* r = rows + 3 * i;
    if (std::isnan(r[0]) || std::isnan(r[1]) || std::isnan(r[2])) return false;
    out = Vec3<double>(r[0], r[1], r[2]);
    return true;
}

}  // namespace

Interpolation parse_interpolation(const std::string& name) {
    const std::string low = lower(name);
    if (low == "slerp") return Interpolation::Slerp;
    if (low == "bezier") return Interpolation::Bezier;
    if (low == "squad") return Interpolation::Squad;
    throw InputError("unknown interpolation '" + name +
                     "': expected 'slerp', 'bezier' or 'squad'");
}

const char* interpolation_name(Interpolation mode) {
    switch (mode) {
        case Interpolation::Slerp: return "slerp";
        case Interpolation::Bezier: return "bezier";
        case Interpolation::Squad: return "squad";
    }
    return "?";
}

Ends parse_ends(const std::string& name) {
    const std::string low = lower(name);
    if (low == "natural") return Ends::Natural;
    if (low == "ease") return Ends::Ease;
    throw InputError("unknown ends '" + name + "': expected 'natural' or 'ease'");
}

const char* ends_name(Ends ends) { return ends == Ends::Ease ? "ease" : "natural"; }

SegmentKind segment_kind(Interpolation mode) {
    switch (mode) {
        case Interpolation::Slerp: return SegmentKind::Slerp;
        case Interpolation::Bezier: return SegmentKind::Bezier;
        case Interpolation::Squad: return SegmentKind::Squad;
    }
    return SegmentKind::Slerp;
}

Curve::Curve(const double* key_times, const double* key_quats, std::size_t n,
             Interpolation mode, const CurveShape& shape)
    : mode_(mode), ends_(shape.ends) {
    validate_keys(key_times, key_quats, n);
    if (!shape.segments.empty() && shape.segments.size() + 1 != n) {
        throw InputError("segments must give one kind per segment: " + std::to_string(n - 1) +
                         " for " + std::to_string(n) + " keys, got " + std::to_string(shape.segments.size()));
    }
    for (std::size_t k = 0; k < shape.segments.size(); ++k) {
        const auto code = static_cast<unsigned>(shape.segments[k]);
        if (code > static_cast<unsigned>(SegmentKind::Squad)) {
            throw InputError("segments[" + std::to_string(k) + "] = " + std::to_string(code) +
                             " is not a segment kind: expected 0 (constant), 1 (slerp), 2 (bezier) or 3 (squad)");
        }
    }
    if (n - 1 > std::numeric_limits<std::uint32_t>::max()) {  // a span's index is 32 bits
        throw InputError("too many keys: " + std::to_string(n) + " (at most 2^32 per curve)");
    }
    validate_velocities(shape.velocity_left, n, "velocity_left");
    validate_velocities(shape.velocity_right, n, "velocity_right");
    times_.assign(key_times, key_times + n);
    keys_ = unit_continuous_keys(key_quats, n);
    if (n >= 2) build(shape);
}

std::vector<SegmentKind> Curve::segment_kinds() const {
    std::vector<SegmentKind> out(spans_.size());
    for (std::size_t k = 0; k < spans_.size(); ++k) out[k] = spans_[k].kind;
    return out;
}

void Curve::build(const CurveShape& shape) {
    const std::size_t n = times_.size();
    const double* t = times_.data();
    const Quat<double>* q = keys_.data();
    std::vector<SegmentKind> kinds = shape.segments;
    if (kinds.empty()) kinds.assign(n - 1, segment_kind(mode_));
    // A segment joins its two keys into a run unless it is constant.
    auto linked = [&](std::size_t k) { return kinds[k] != SegmentKind::Constant; };
    auto uses = [&](std::size_t i, SegmentKind kind) {
        return (i > 0 && kinds[i - 1] == kind) || (i + 1 < n && kinds[i] == kind);
    };

    // Per key: Bezier control points a (leaving), b (arriving); squad inner
    // points sp (leaving), sm (arriving). Only what a neighbouring segment uses.
    std::vector<Quat<double>> a(n), b(n), sp(n), sm(n);
    parallel_for(n, kKeysPerThread, 0, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t i = lo; i < hi; ++i) {
            const bool bezier = uses(i, SegmentKind::Bezier), squad = uses(i, SegmentKind::Squad);
            if (!bezier && !squad) continue;
            const bool has_prev = i > 0 && linked(i - 1), has_next = i + 1 < n && linked(i);
            const double dm = i > 0 ? t[i] - t[i - 1] : 0.0, dp = i + 1 < n ? t[i + 1] - t[i] : 0.0;
            Vec3<double> w_left, w_right;
            const bool fixed_left = given_velocity(shape.velocity_left, i, w_left);
            const bool fixed_right = given_velocity(shape.velocity_right, i, w_right);
            const bool ease_left = !has_next && ends_ == Ends::Ease;   // arriving at a run's last key
            const bool ease_right = !has_prev && ends_ == Ends::Ease;  // leaving a run's first key
            Neighbours<double> nb;
            if (has_prev || has_next) {
                nb = neighbours(has_prev ? &q[i - 1] : nullptr, q[i], has_next ? &q[i + 1] : nullptr, dm, dp);
            }
            if (bezier) {
                Vec3<double> rule(0, 0, 0);
                const bool needs_rule = (!fixed_left || !fixed_right) && (has_prev || has_next) &&
                                        !(has_prev != has_next && ends_ == Ends::Ease);
                if (needs_rule) rule = bisect_velocity(nb, q[i]);
                bezier_points(q[i], fixed_left ? w_left : rule, fixed_right ? w_right : rule, dm, dp, a[i], b[i]);
            }
            if (squad) {
                const Vec3<double> still(0, 0, 0);
                const bool classic = (!fixed_left && !ease_left) || (!fixed_right && !ease_right);
                const Quat<double> s = classic && (has_prev || has_next) ? squad_intermediate(nb, q[i]) : q[i];
                if (i + 1 < n) {
                    sp[i] = fixed_right || ease_right
                                ? squad_leaving(q[i], q[i + 1], dp, fixed_right ? w_right : still)
                                : s;
                }
                if (i > 0) {
                    sm[i] = fixed_left || ease_left
                                ? squad_arriving(q[i - 1], q[i], dm, fixed_left ? w_left : still)
                                : s;
                }
            }
        }
    });

    // Each segment's own record, in the array of its kind (filled in key
    // order, so a curve of one kind has index == k).
    spans_.resize(n - 1);
    std::size_t count[4] = {0, 0, 0, 0};
    for (std::size_t k = 0; k + 1 < n; ++k) {
        const auto c = static_cast<std::size_t>(kinds[k]);
        spans_[k] = Span{1.0 / (t[k + 1] - t[k]), static_cast<std::uint32_t>(count[c]++), kinds[k]};
        uniform_ = uniform_ && kinds[k] == kinds[0];
    }
    constants_.resize(count[0]);
    slerps_.resize(count[1]);
    beziers_.resize(count[2]);
    squads_.resize(count[3]);
    parallel_for(n - 1, kKeysPerThread, 0, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t k = lo; k < hi; ++k) {
            const Span& span = spans_[k];
            switch (span.kind) {
                case SegmentKind::Constant:
                    constants_[span.index] = ConstantSegment{q[k], q[k + 1]};
                    break;
                case SegmentKind::Slerp:
                    slerps_[span.index] =
                        SlerpSegment{Arc<double>(q[k], q[k + 1]), log_rotvec(glm::conjugate(q[k]) * q[k + 1]) * span.inv_dt};
                    break;
                case SegmentKind::Bezier:
                    beziers_[span.index] = BezierSegment{SphericalCubic<double>(q[k], a[k], b[k + 1], q[k + 1])};
                    break;
                case SegmentKind::Squad:
                    squads_[span.index] = SquadSegment{Arc<double>(q[k], q[k + 1]), Arc<double>(sp[k], sm[k + 1])};
                    break;
            }
        }
    });
}

// Finds the segment of each time; sorted times walk forward from the last hit.
struct Curve::Cursor {
    const double* t;
    std::size_t n;  // keys, >= 2
    std::size_t k = 0;

    enum Where { Before, Inside, After };

    Where locate(double x) {
        if (x < t[0]) return Before;
        if (x > t[n - 1]) return After;
        const std::size_t last = n - 2;
        if (x >= t[k]) {
            for (int step = 0; step < kWalkSteps; ++step) {
                if (k == last || x < t[k + 1]) return Inside;
                ++k;
            }
            k = static_cast<std::size_t>(std::upper_bound(t + k, t + n, x) - t) - 1;
        } else {
            k = static_cast<std::size_t>(std::upper_bound(t, t + k + 1, x) - t) - 1;
        }
        if (k > last) k = last;  // x == t[n-1]: end of the last segment
        return Inside;
    }
};

template <typename Out, typename Lookup>
void Curve::walk(const double* times, std::size_t m, unsigned threads, Out& out, Lookup&& lookup) const {
    const Quat<double> first = keys_.front(), last = keys_.back();
    parallel_for(m, kSamplesPerThread, threads, [&](std::size_t lo, std::size_t hi) {
        Cursor cur{times_.data(), times_.size()};
        for (std::size_t i = lo; i < hi; ++i) {
            const double x = times[i];
            const Cursor::Where w = cur.locate(x);
            if (w == Cursor::Inside) {
                lookup(cur.k, [&](const auto& seg) { out.inside(i, seg, times_of(cur.k), x); });
            } else {
                out.still(i, w == Cursor::Before ? first : last);
            }
        }
    });
}

template <typename Out>
void Curve::sample(const double* times, std::size_t m, unsigned threads, Out&& out) const {
    validate_finite(times, m, "times");
    if (times_.size() == 1) {
        for (std::size_t i = 0; i < m; ++i) out.still(i, keys_[0]);
        return;
    }
    // The segment's type: fixed for the whole call when the curve has one kind.
    auto of = [](const auto& segments) {
        return [&segments](std::size_t k, auto&& f) { f(segments[k]); };
    };
    auto mixed = [this](std::size_t k, auto&& f) {
        const Span& s = spans_[k];
        switch (s.kind) {
            case SegmentKind::Constant: return f(constants_[s.index]);
            case SegmentKind::Slerp: return f(slerps_[s.index]);
            case SegmentKind::Bezier: return f(beziers_[s.index]);
            case SegmentKind::Squad: return f(squads_[s.index]);
        }
    };
    if (!uniform_) return walk(times, m, threads, out, mixed);
    switch (spans_[0].kind) {
        case SegmentKind::Constant: return walk(times, m, threads, out, of(constants_));
        case SegmentKind::Slerp: return walk(times, m, threads, out, of(slerps_));
        case SegmentKind::Bezier: return walk(times, m, threads, out, of(beziers_));
        case SegmentKind::Squad: return walk(times, m, threads, out, of(squads_));
    }
}

namespace {

void store_vec3(const Vec3<double>& v, double* out) {
    out[0] = v.x;
    out[1] = v.y;
    out[2] = v.z;
}

// What each evaluation stores: at a time inside a segment (the segment's own
// kernel) and where the curve is still (one key, or outside the keys).
struct Values {
    double* out;
    void still(std::size_t i, const Quat<double>& q) const { store_wxyz(q, out + 4 * i); }
    template <typename Seg>
    void inside(std::size_t i, const Seg& seg, const SegmentTimes& s, double x) const {
        store_wxyz(seg.value(s, x), out + 4 * i);
    }
};

struct Velocities {
    double* out;
    void still(std::size_t i, const Quat<double>&) const { store_vec3(Vec3<double>(0, 0, 0), out + 3 * i); }
    template <typename Seg>
    void inside(std::size_t i, const Seg& seg, const SegmentTimes& s, double x) const {
        store_vec3(seg.velocity(s, x), out + 3 * i);
    }
};

struct ValuesAndVelocities {
    double* quats;
    double* omega;
    void still(std::size_t i, const Quat<double>& q) const {
        store_wxyz(q, quats + 4 * i);
        store_vec3(Vec3<double>(0, 0, 0), omega + 3 * i);
    }
    template <typename Seg>
    void inside(std::size_t i, const Seg& seg, const SegmentTimes& s, double x) const {
        Quat<double> q;
        Vec3<double> w;
        seg.both(s, x, q, w);
        store_wxyz(q, quats + 4 * i);
        store_vec3(w, omega + 3 * i);
    }
};

}  // namespace

void Curve::evaluate(const double* times, std::size_t m, double* out, unsigned threads) const {
    sample(times, m, threads, Values{out});
}

void Curve::angular_velocity(const double* times, std::size_t m, double* out, unsigned threads) const {
    sample(times, m, threads, Velocities{out});
}

void Curve::evaluate_with_velocity(const double* times, std::size_t m, double* quats_out, double* omega_out,
                                   unsigned threads) const {
    sample(times, m, threads, ValuesAndVelocities{quats_out, omega_out});
}

void control_points(const double* key_times, const double* key_quats, std::size_t n,
                    double* a_out, double* b_out, Ends ends) {
    validate_keys(key_times, key_quats, n);
    const std::vector<Quat<double>> q = unit_continuous_keys(key_quats, n);
    std::vector<Quat<double>> a(n), b(n);
    bezier_control_points(key_times, q.data(), n, a.data(), b.data());
    if (ends == Ends::Ease && n >= 2) {  // at rest at both ends (MATH.md, "Ends")
        a[0] = b[0] = q[0];
        a[n - 1] = b[n - 1] = q[n - 1];
    }
    for (std::size_t i = 0; i < n; ++i) {
        store_wxyz(a[i], a_out + 4 * i);
        store_wxyz(b[i], b_out + 4 * i);
    }
}

void make_continuous_rows(const double* quats, std::size_t n, double* out) {
    validate_quats(quats, n, "quats");
    std::vector<Quat<double>> q(n);
    for (std::size_t i = 0; i < n; ++i) q[i] = load_wxyz<double>(quats + 4 * i);
    make_continuous(q.data(), n);
    for (std::size_t i = 0; i < n; ++i) store_wxyz(q[i], out + 4 * i);
}

void slerp_rows(const double* q0, const double* q1, const double* u, std::size_t m, double* out) {
    validate_quat(q0, "q0");
    validate_quat(q1, "q1");
    validate_finite(u, m, "u");
    const Quat<double> a = load_wxyz<double>(q0), b = load_wxyz<double>(q1);
    parallel_for(m, kSamplesPerThread, 0, [&](std::size_t lo, std::size_t hi) {
        for (std::size_t i = lo; i < hi; ++i) store_wxyz(slerp_short(a, b, u[i]), out + 4 * i);
    });
}

}  // namespace quatbezier
