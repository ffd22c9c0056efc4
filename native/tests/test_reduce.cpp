// Key reduction: Blender's channel conventions, and reduce_keys' promises
// (ends and forced keys kept, every sample within the tolerance, threads
// without effect), checked with an independent Hermite.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "helpers.hpp"
#include "quatbezier/errors.hpp"
#include "quatbezier/logexp.hpp"
#include "quatbezier/reduce.hpp"

using namespace quatbezier;
using qbtest::SameRotation;

namespace {

Quat<double> about(int axis, double angle) {
    double v[3] = {0, 0, 0};
    v[axis] = std::sin(angle / 2);
    return quat_wxyz(std::cos(angle / 2), v[0], v[1], v[2]);
}

// Quaternion channels and one-sided slopes (dq/dt = 1/2 q (0, w)) of the curve at frames.
void channels_of(const Curve& c, const std::vector<double>& f, std::vector<double>& v,
                 std::vector<double>& sl, std::vector<double>& sr) {
    const std::size_t m = f.size();
    v.assign(4 * m, 0), sl.assign(4 * m, 0), sr.assign(4 * m, 0);
    std::vector<double> w(3 * m), before(f), wl(3 * m);
    for (auto& x : before) x = std::nextafter(x, -INFINITY);
    c.evaluate_with_velocity(f.data(), m, v.data(), w.data());
    c.angular_velocity(before.data(), m, wl.data());
    for (std::size_t i = 0; i < m; ++i) {
        const Quat<double> q = load_wxyz<double>(&v[4 * i]);
        store_wxyz(q * quat_wxyz(0.0, w[3 * i], w[3 * i + 1], w[3 * i + 2]) * 0.5, &sr[4 * i]);
        store_wxyz(q * quat_wxyz(0.0, wl[3 * i], wl[3 * i + 1], wl[3 * i + 2]) * 0.5, &sl[4 * i]);
    }
}

}  // namespace

TEST(Reduce, ChannelsFollowBlendersConventions) {
    const ChannelLayout xyz = parse_layout("EULER", "XYZ"), zxy = parse_layout("euler", "zxy");
    const double e[3] = {0.3, -1.1, 2.0};
    // Blender's XYZ applies X first: R = Rz Ry Rx.
    EXPECT_TRUE(SameRotation(channels_to_quat(xyz, e), about(2, 2.0) * about(1, -1.1) * about(0, 0.3), 1e-15, "XYZ"));
    EXPECT_TRUE(SameRotation(channels_to_quat(zxy, e), about(1, -1.1) * about(0, 0.3) * about(2, 2.0), 1e-15, "ZXY"));
    const ChannelLayout aa = parse_layout("AXIS_ANGLE", "");
    const double turn[4] = {0.8, 0.0, 0.0, -5.0}, none[4] = {2.0, 0.0, 0.0, 0.0};
    EXPECT_TRUE(SameRotation(channels_to_quat(aa, turn), about(2, -0.8), 1e-15, "axis-angle, axis scaled"));
    EXPECT_TRUE(SameRotation(channels_to_quat(aa, none), identity<double>(), 0.0, "zero axis"));
    const double q[4] = {2.0, 0.0, 2.0, 0.0};
    EXPECT_TRUE(SameRotation(channels_to_quat(parse_layout("quaternion", ""), q), about(1, kPi<double>() / 2), 1e-15,
                             "normalised"));
    EXPECT_THROW(parse_layout("euler", "XYX"), InputError);
    EXPECT_THROW(parse_layout("matrix", ""), InputError);
}

TEST(Reduce, KeepsEndsAndForcedKeysAndHoldsTheToleranceOnEverySample) {
    std::mt19937_64 rng(41);
    const ChannelLayout layout = parse_layout("quaternion", "");
    for (int trial = 0; trial < 20; ++trial) {
        qbtest::Keys k = qbtest::random_keys(rng, 6, 0.8);
        for (auto& t : k.t) t *= 10;  // keys ~15 frames apart: a curve worth reducing
        const Curve c(k.t.data(), k.q.data(), k.size(), Interpolation::Bezier);
        std::vector<double> f;
        for (double x = k.t.front(); x < k.t.back(); x += 0.25) f.push_back(x);
        f.push_back(k.t.back());
        std::vector<double> v, sl, sr;
        channels_of(c, f, v, sl, sr);
        std::vector<std::uint8_t> forced(f.size(), 0);
        forced[f.size() / 3] = 1;
        const double tol = 0.2 / qbtest::kDeg;
        const Reduction r1 = reduce_keys(c, layout, f.data(), v.data(), sl.data(), sr.data(), forced.data(),
                                         f.size(), tol, 0.05, 1);
        const Reduction r4 = reduce_keys(c, layout, f.data(), v.data(), sl.data(), sr.data(), forced.data(),
                                         f.size(), tol, 0.05, 4);
        ASSERT_EQ(r1.kept, r4.kept);
        ASSERT_EQ(r1.kept.front(), 0u);
        ASSERT_EQ(r1.kept.back(), f.size() - 1);
        ASSERT_NE(std::find(r1.kept.begin(), r1.kept.end(), f.size() / 3), r1.kept.end());
        ASSERT_LT(r1.kept.size(), f.size() / 4) << "trial " << trial;
        ASSERT_LE(r1.max_error, tol);
        // every 0.05 frame (the spacing) between kept keys, recomputed here
        double seen = 0;
        for (std::size_t n = 0; n + 1 < r1.kept.size(); ++n) {
            const std::size_t i = r1.kept[n], j = r1.kept[n + 1];
            const double h = f[j] - f[i];
            for (double x = f[i] + 0.05; x < f[j] - 1e-9; x += 0.05) {
                const double u = (x - f[i]) / h;
                double y[4];
                for (int ch = 0; ch < 4; ++ch) {
                    y[ch] = (2 * u * u * u - 3 * u * u + 1) * v[4 * i + ch] + (u * u * u - 2 * u * u + u) * h * sr[4 * i + ch] +
                            (-2 * u * u * u + 3 * u * u) * v[4 * j + ch] + (u * u * u - u * u) * h * sl[4 * j + ch];
                }
                double truth[4];
                c.evaluate(&x, 1, truth);
                Quat<double> got = normalized(load_wxyz<double>(y));
                const Quat<double> want = load_wxyz<double>(truth);
                if (dot4(got, want) < 0) got = -got;
                seen = std::max(seen, glm::length(log_rotvec(glm::conjugate(want) * got)));
            }
        }
        ASSERT_LE(seen, tol * (1 + 1e-9)) << "trial " << trial;
    }
}

// fit_vector_keys (location reduction): a straight, evenly timed path needs
// only its two ends; a bend in it needs a key near the bend, and of the keys
// that serve equally, a preferred one is taken.
TEST(FitVectorKeys, FewestKeysAndPreferredFrames) {
    std::vector<double> f, v, x, y;
    for (int k = 0; k <= 20; ++k) {
        f.push_back(k);
        const double t = k;
        v.insert(v.end(), {t, t < 10 ? 0.0 : t - 10, 1.0});
    }
    for (int s = 0; s <= 400; ++s) {
        const double t = 0.05 * s;
        x.push_back(t);
        y.insert(y.end(), {t, t < 10 ? 0.0 : t - 10, 1.0});   // linear between the keys
    }
    std::vector<std::uint8_t> forced(f.size(), 0), preferred(f.size(), 0);
    const FittedReduction straight = fit_vector_keys(3, f.data(), v.data(), 11, x.data(), y.data(), 201,
                                                     forced.data(), preferred.data(), 1e-9, 1);
    ASSERT_EQ(straight.kept, (std::vector<std::size_t>{0, 10}));
    EXPECT_LE(straight.max_error, 1e-9);
    EXPECT_NEAR(straight.slopes_right[0], 1.0, 1e-9);
    // the bend at frame 10 takes a key there: exactly three keys
    const FittedReduction bent = fit_vector_keys(3, f.data(), v.data(), f.size(), x.data(), y.data(), x.size(),
                                                 forced.data(), preferred.data(), 1e-6, 1);
    ASSERT_EQ(bent.kept, (std::vector<std::size_t>{0, 10, 20}));
    // a loose tolerance lets several frames serve: the preferred one is taken, no key more
    const double loose = 0.6;
    const FittedReduction plain = fit_vector_keys(3, f.data(), v.data(), f.size(), x.data(), y.data(), x.size(),
                                                  forced.data(), preferred.data(), loose, 1);
    ASSERT_EQ(plain.kept.size(), 3u);
    const std::size_t other = plain.kept[1] == 9 ? 11 : 9;
    preferred[other] = 1;
    const FittedReduction pref = fit_vector_keys(3, f.data(), v.data(), f.size(), x.data(), y.data(), x.size(),
                                                 forced.data(), preferred.data(), loose, 1);
    ASSERT_EQ(pref.kept, (std::vector<std::size_t>{0, other, 20}));
    EXPECT_LE(pref.max_error, loose);
    EXPECT_THROW(fit_vector_keys(3, f.data(), v.data(), f.size(), x.data(), y.data(), x.size(), forced.data(),
                                 preferred.data(), 0.0, 1),
                 InputError);
}
