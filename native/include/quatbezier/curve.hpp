// A rotation curve through keys: built once (keys checked, normalised and
// made continuous, control points computed, fixed arcs precomputed) and then
// evaluated at many times. Evaluation allocates nothing per sample; sorted
// sample times are located by walking forward from the previous segment
// instead of a fresh binary search.
//
// Each segment between two keys has its own kind (docs/MATH.md): constant
// (the first key's orientation up to the next key, where the curve jumps),
// slerp, spherical Bezier or squad; by default every segment is of the
// curve's interpolation. A key whose neighbour on one side is missing or
// behind a constant segment ends a run, where the curve's Ends rule applies
// (NATURAL: mirrored neighbour; EASE: at rest). A key may also be given its
// angular velocity on either side (arriving and leaving): the Bezier and squad
// segments there take it instead of the rule.
//
// Units and conventions: key and sample times are frames (any real numbers,
// key times strictly increasing); quaternions are rows (w, x, y, z); angular
// velocity is in radians per frame, in the body frame: dq/dt = 1/2 q (x) (0, w).
// Before the first key and after the last the curve holds the end value (and
// its angular velocity is zero). At a key time the value and angular velocity
// are those of the segment that starts there (the last key: of the last segment).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "quatbezier/construction.hpp"
#include "quatbezier/de_casteljau.hpp"
#include "quatbezier/quat.hpp"
#include "quatbezier/slerp.hpp"

namespace quatbezier {

enum class Interpolation { Slerp, Bezier, Squad };

/// The kind of one segment; the numbers are the ones the Python module takes.
enum class SegmentKind : std::uint8_t { Constant = 0, Slerp = 1, Bezier = 2, Squad = 3 };

/// "slerp", "bezier" or "squad", any case. Throws InputError otherwise.
Interpolation parse_interpolation(const std::string& name);
const char* interpolation_name(Interpolation mode);
/// "natural" or "ease", any case. Throws InputError otherwise.
Ends parse_ends(const std::string& name);
const char* ends_name(Ends ends);
SegmentKind segment_kind(Interpolation mode);

/// What a curve may say beyond its keys and interpolation.
struct CurveShape {
    /// n - 1 segment kinds; empty: every segment of the curve's interpolation.
    std::vector<SegmentKind> segments;
    /// n rows (x, y, z) each, or nullptr: the angular velocity (radians per
    /// frame, body frame) arriving at / leaving each key; a row with a NaN
    /// leaves that side to the rule.
    const double* velocity_left = nullptr;
    const double* velocity_right = nullptr;
    Ends ends = Ends::Natural;
};

/// Segment k's times: [t0, t1] frames, inv_dt = 1 / (t1 - t0).
struct SegmentTimes {
    double t0, t1, inv_dt;
    double u(double x) const { return (x - t0) * inv_dt; }
};

// One type per segment kind (docs/MATH.md, "Segments"), each holding only
// what its own evaluation needs; each gives the value, the body angular
// velocity (radians per frame) and both at once at a time x inside [t0, t1].

/// Holds the first key's orientation up to t1, where it jumps to the next.
struct ConstantSegment {
    Quat<double> first, next;
    // compared in time, not in u: (t1 - t0) * inv_dt may round below 1
    Quat<double> value(const SegmentTimes& s, double x) const { return x < s.t1 ? first : next; }
    Vec3<double> velocity(const SegmentTimes&, double) const { return Vec3<double>(0, 0, 0); }
    void both(const SegmentTimes& s, double x, Quat<double>& q, Vec3<double>& w) const {
        q = value(s, x);
        w = Vec3<double>(0, 0, 0);
    }
};

/// The great arc between the keys at a constant angular velocity.
struct SlerpSegment {
    Arc<double> arc;
    Vec3<double> omega;
    Quat<double> value(const SegmentTimes& s, double x) const {
        const Quat<double> p = arc.at(s.u(x));
        return p * (1.0 / norm4(p));
    }
    Vec3<double> velocity(const SegmentTimes&, double) const { return omega; }
    void both(const SegmentTimes& s, double x, Quat<double>& q, Vec3<double>& w) const {
        q = value(s, x);
        w = omega;
    }
};

/// Velocity and value-with-velocity of a segment whose derivative is carried
/// along its evaluation (Bezier, squad): d/dt = d/du * du/dt.
template <typename Seg>
Vec3<double> jet_velocity(const Seg& seg, const SegmentTimes& s, double x) {
    const QuatJet<double> j = seg.jet(s, x);
    return body_angular_velocity(j.v, j.d) * s.inv_dt;
}
template <typename Seg>
void jet_both(const Seg& seg, const SegmentTimes& s, double x, Quat<double>& q, Vec3<double>& w) {
    const QuatJet<double> j = seg.jet(s, x);
    q = j.v * (1.0 / norm4(j.v));
    w = body_angular_velocity(j.v, j.d) * s.inv_dt;
}

/// Shoemake's spherical Bezier q_k, a_k, b_{k+1}, q_{k+1} (de Casteljau with slerp).
struct BezierSegment {
    SphericalCubic<double> cubic;
    Quat<double> value(const SegmentTimes& s, double x) const { return cubic.at(s.u(x)); }
    QuatJet<double> jet(const SegmentTimes& s, double x) const { return cubic.jet(s.u(x)); }
    Vec3<double> velocity(const SegmentTimes& s, double x) const { return jet_velocity(*this, s, x); }
    void both(const SegmentTimes& s, double x, Quat<double>& q, Vec3<double>& w) const { jet_both(*this, s, x, q, w); }
};

/// Squad: slerp(slerp(q_k, q_{k+1}, u), slerp(s+_k, s-_{k+1}, u), 2u(1 - u)).
struct SquadSegment {
    Arc<double> keys, inner;
    Quat<double> value(const SegmentTimes& s, double x) const {
        const double u = s.u(x);
        const Quat<double> p = Arc<double>(keys.at(u), inner.at(u)).at(2.0 * u * (1.0 - u));
        return p * (1.0 / norm4(p));
    }
    QuatJet<double> jet(const SegmentTimes& s, double x) const {
        const double u = s.u(x);
        const QuatJet<double> outer{keys.at(u), keys.derivative(u)};
        const QuatJet<double> in{inner.at(u), inner.derivative(u)};
        return slerp_jet(outer, in, 2.0 * u * (1.0 - u), 2.0 - 4.0 * u);
    }
    Vec3<double> velocity(const SegmentTimes& s, double x) const { return jet_velocity(*this, s, x); }
    void both(const SegmentTimes& s, double x, Quat<double>& q, Vec3<double>& w) const { jet_both(*this, s, x, q, w); }
};

class Curve {
public:
    /// key_quats: n rows (w, x, y, z). Throws InputError on bad keys or shape.
    Curve(const double* key_times, const double* key_quats, std::size_t n, Interpolation mode,
          const CurveShape& shape = {});

    std::size_t size() const { return times_.size(); }
    Interpolation interpolation() const { return mode_; }
    Ends ends() const { return ends_; }
    /// The kind of each of the size() - 1 segments.
    std::vector<SegmentKind> segment_kinds() const;
    const std::vector<double>& key_times() const { return times_; }
    /// The keys as used: unit length and continuous.
    const std::vector<Quat<double>>& keys() const { return keys_; }

    /// out: m rows (w, x, y, z), unit norm, continuous along sorted times.
    /// threads = 0 picks default_thread_count(). Throws InputError on a
    /// non-finite time (before writing anything).
    void evaluate(const double* times, std::size_t m, double* out, unsigned threads = 0) const;

    /// out: m rows (x, y, z), radians per frame, body frame.
    void angular_velocity(const double* times, std::size_t m, double* out,
                          unsigned threads = 0) const;

    /// Both at once (what writing keys with handles needs): quats_out as
    /// evaluate() (equal to it within a few ulps: the value is the one the
    /// derivative is carried along), omega_out as angular_velocity(). One
    /// de Casteljau pass per sample instead of two.
    void evaluate_with_velocity(const double* times, std::size_t m, double* quats_out,
                                double* omega_out, unsigned threads = 0) const;

private:
    // Segment k: its kind and its index in that kind's array (16 bytes; the
    // times come from times_). A slerp segment costs 16 + 96 bytes, a Bezier
    // one 16 + 216, instead of one 400-byte record able to be any of them.
    struct Span {
        double inv_dt;
        std::uint32_t index;
        SegmentKind kind;
    };

    void build(const CurveShape& shape);

    struct Cursor;  // segment search state of one thread

    SegmentTimes times_of(std::size_t k) const { return {times_[k], times_[k + 1], spans_[k].inv_dt}; }
    /// Runs out's kernel at each time: the one-key and outside-the-keys cases
    /// here, once for all three quantities; inside, the kernel of the
    /// segment's own type, chosen once per call when every segment is of one kind.
    template <typename Out>
    void sample(const double* times, std::size_t m, unsigned threads, Out&& out) const;
    template <typename Out, typename Lookup>
    void walk(const double* times, std::size_t m, unsigned threads, Out& out, Lookup&& lookup) const;

    Interpolation mode_;
    Ends ends_ = Ends::Natural;
    std::vector<double> times_;
    std::vector<Quat<double>> keys_;
    std::vector<Span> spans_;
    bool uniform_ = true;  // every segment of one kind: spans_[k].index == k
    std::vector<ConstantSegment> constants_;
    std::vector<SlerpSegment> slerps_;
    std::vector<BezierSegment> beziers_;
    std::vector<SquadSegment> squads_;
};

/// Bezier control points a, b (n each) of keys made unit and continuous,
/// one run through all keys with the given end rule.
void control_points(const double* key_times, const double* key_quats, std::size_t n,
                    double* a_out, double* b_out, Ends ends = Ends::Natural);

/// Copy of quats (n rows) with signs made continuous; no normalisation.
void make_continuous_rows(const double* quats, std::size_t n, double* out);

/// Short-way slerp of q0 -> q1 at each of m parameters.
void slerp_rows(const double* q0, const double* q1, const double* u, std::size_t m, double* out);

}  // namespace quatbezier
