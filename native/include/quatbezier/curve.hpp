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
    // Everything segment k = [t_k, t_{k+1}] needs, in one cache-friendly place.
    struct Segment {
        double t0 = 0, t1 = 0, inv_dt = 0;
        SegmentKind kind = SegmentKind::Slerp;
        SphericalCubic<double> cubic;  // bezier: q_k, a_k, b_{k+1}, q_{k+1}
        Arc<double> keys;              // constant, slerp and squad: q_k -> q_{k+1}
        Arc<double> inner;             // squad: s+_k -> s-_{k+1}
        Vec3<double> omega{0, 0, 0};   // slerp: constant angular velocity
    };

    void build(const CurveShape& shape);

    struct Cursor;  // segment search state of one thread

    template <typename Kernel>
    void run(const double* times, std::size_t m, unsigned threads, Kernel&& kernel) const;

    Quat<double> value(const Segment& s, double x) const;
    Vec3<double> velocity(const Segment& s, double u) const;
    /// Value and d/du (bezier and squad; slerp's velocity is s.omega).
    QuatJet<double> jet(const Segment& s, double u) const;

    Interpolation mode_;
    Ends ends_ = Ends::Natural;
    std::vector<double> times_;
    std::vector<Quat<double>> keys_;
    std::vector<Segment> segments_;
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
