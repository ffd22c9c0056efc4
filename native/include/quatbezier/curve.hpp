// A rotation curve through keys: built once (keys checked, normalised and
// made continuous, control points computed, fixed arcs precomputed) and then
// evaluated at many times. Evaluation allocates nothing per sample; sorted
// sample times are located by walking forward from the previous segment
// instead of a fresh binary search.
//
// Units and conventions: key and sample times are frames (any real numbers,
// key times strictly increasing); quaternions are rows (w, x, y, z); angular
// velocity is in radians per frame, in the body frame: dq/dt = 1/2 q (x) (0, w).
// Before the first key and after the last the curve holds the end value (and
// its angular velocity is zero). At a key time the angular velocity is that of
// the segment that starts there (the last key: of the last segment).
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "quatbezier/de_casteljau.hpp"
#include "quatbezier/quat.hpp"
#include "quatbezier/slerp.hpp"

namespace quatbezier {

enum class Interpolation { Slerp, Bezier, Squad };

/// "slerp", "bezier" or "squad", any case. Throws InputError otherwise.
Interpolation parse_interpolation(const std::string& name);
const char* interpolation_name(Interpolation mode);

class Curve {
public:
    /// key_quats: n rows (w, x, y, z). Throws InputError on bad keys.
    Curve(const double* key_times, const double* key_quats, std::size_t n, Interpolation mode);

    std::size_t size() const { return times_.size(); }
    Interpolation interpolation() const { return mode_; }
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
        double t0 = 0, inv_dt = 0;
        SphericalCubic<double> cubic;  // bezier: q_k, a_k, b_{k+1}, q_{k+1}
        Arc<double> keys;              // slerp and squad: q_k -> q_{k+1}
        Arc<double> inner;             // squad: s_k -> s_{k+1}
        Vec3<double> omega{0, 0, 0};   // slerp: constant angular velocity
    };

    struct Cursor;  // segment search state of one thread

    template <typename Kernel>
    void run(const double* times, std::size_t m, unsigned threads, Kernel&& kernel) const;

    Quat<double> value(const Segment& s, double u) const;
    Vec3<double> velocity(const Segment& s, double u) const;
    /// Value and d/du (bezier and squad; slerp's velocity is s.omega).
    QuatJet<double> jet(const Segment& s, double u) const;

    Interpolation mode_;
    std::vector<double> times_;
    std::vector<Quat<double>> keys_;
    std::vector<Segment> segments_;
};

/// Bezier control points a, b (n each) of keys made unit and continuous.
void control_points(const double* key_times, const double* key_quats, std::size_t n,
                    double* a_out, double* b_out);

/// Copy of quats (n rows) with signs made continuous; no normalisation.
void make_continuous_rows(const double* quats, std::size_t n, double* out);

/// Short-way slerp of q0 -> q1 at each of m parameters.
void slerp_rows(const double* q0, const double* q1, const double* u, std::size_t m, double* out);

}  // namespace quatbezier
