// Shoemake's Double/Bisect construction, its non-uniform generalisation and
// the squad inner points, checked against the formulas of MATH.md.
#include <gtest/gtest.h>

#include "helpers.hpp"
#include "quatbezier/construction.hpp"
#include "quatbezier/continuity.hpp"
#include "quatbezier/squad.hpp"

using namespace quatbezier;
using qbtest::random_quat;
using qbtest::SameQuat;

namespace {

std::vector<Quat<double>> continuous(const qbtest::Keys& k) {
    std::vector<Quat<double>> q(k.size());
    for (std::size_t i = 0; i < k.size(); ++i) q[i] = normalized(k.quat(i));
    make_continuous(q.data(), q.size());
    return q;
}

}  // namespace

TEST(Construction, DoubleAndBisect) {
    std::mt19937_64 rng(11);
    for (int trial = 0; trial < 1000; ++trial) {
        const Quat<double> p = random_quat(rng);
        Quat<double> q = random_quat(rng);
        if (dot4(p, q) < 0) q = -q;  // as for continuous keys: Double then stays within 180 deg
        const Quat<double> d = Double(p, q);
        EXPECT_NEAR(norm4(d), 1.0, 1e-14);
        // q is the midpoint of p and Double(p, q)
        EXPECT_NEAR(sphere_angle(p, q), sphere_angle(q, d), 1e-12);
        Quat<double> m;
        ASSERT_TRUE(Bisect(p, d, m));
        EXPECT_TRUE(SameQuat(m, q, 1e-12, "Bisect(p, Double(p, q)) == q"));
    }
    Quat<double> out;
    EXPECT_FALSE(Bisect(identity<double>(), -identity<double>(), out));
}

TEST(Construction, UniformSpacingReducesToTheSeedRule) {
    std::mt19937_64 rng(12);
    for (int trial = 0; trial < 200; ++trial) {
        qbtest::Keys k = qbtest::random_keys(rng, 8, 1.5);
        for (std::size_t i = 0; i < k.size(); ++i) k.t[i] = 2.0 * static_cast<double>(i);
        const auto q = continuous(k);
        std::vector<Quat<double>> a(q.size()), b(q.size());
        bezier_control_points(k.t.data(), q.data(), q.size(), a.data(), b.data());
        for (std::size_t n = 1; n + 1 < q.size(); ++n) {
            Quat<double> ap;
            ASSERT_TRUE(Bisect(Double(q[n - 1], q[n]), q[n + 1], ap));
            const Quat<double> an = slerp(q[n], ap, 1.0 / 3.0);
            EXPECT_TRUE(SameQuat(a[n], an, 1e-12, qbtest::at_key(trial, n, k.t[n])));
            EXPECT_TRUE(SameQuat(b[n], Double(an, q[n]), 1e-12, qbtest::at_key(trial, n, k.t[n])));
        }
    }
}

TEST(Construction, EndsUseTheMirroredNeighbour) {
    std::mt19937_64 rng(13);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 6);
        const auto q = continuous(k);
        const std::size_t last = q.size() - 1;
        std::vector<Quat<double>> a(q.size()), b(q.size());
        bezier_control_points(k.t.data(), q.data(), q.size(), a.data(), b.data());
        EXPECT_TRUE(SameQuat(a[0], slerp(q[0], q[1], 1.0 / 3.0), 1e-12, "a_0"));
        EXPECT_TRUE(SameQuat(b[last], slerp(q[last], q[last - 1], 1.0 / 3.0), 1e-12, "b_N"));
        const auto first_nb = neighbours<double>(nullptr, q[0], &q[1], 0.0, k.t[1] - k.t[0]);
        const auto last_nb = neighbours<double>(&q[last - 1], q[last], nullptr, k.t[last] - k.t[last - 1], 0.0);
        EXPECT_TRUE(SameQuat(squad_intermediate(first_nb, q[0]), q[0], 1e-12, "s_0"));
        EXPECT_TRUE(SameQuat(squad_intermediate(last_nb, q[last]), q[last], 1e-12, "s_N"));
    }
}

TEST(Construction, ControlPointsMatchTheNonUniformFormula) {
    // MATH.md step by step, written out here with slerp instead of exp/log
    // where the two agree, for irregular key times.
    std::mt19937_64 rng(14);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 7, 1.2);
        const auto q = continuous(k);
        std::vector<Quat<double>> a(q.size()), b(q.size());
        bezier_control_points(k.t.data(), q.data(), q.size(), a.data(), b.data());
        for (std::size_t n = 1; n + 1 < q.size(); ++n) {
            const double dm = k.t[n] - k.t[n - 1], dp = k.t[n + 1] - k.t[n], h = (dm + dp) / 2;
            // moving q_{n-1} along its arc to time distance h: slerp(q_n, q_{n-1}, h/dm)
            const Quat<double> qm = slerp(q[n], q[n - 1], h / dm);
            const Quat<double> qp = slerp(q[n], q[n + 1], h / dp);
            Quat<double> ap;
            ASSERT_TRUE(Bisect(Double(qm, q[n]), qp, ap));
            const Quat<double> an = slerp(q[n], ap, dp / (3 * h));
            const Quat<double> bn = slerp(q[n], ap, -dm / (3 * h));
            EXPECT_TRUE(SameQuat(a[n], an, 1e-11, qbtest::at_key(trial, n, k.t[n])));
            EXPECT_TRUE(SameQuat(b[n], bn, 1e-11, qbtest::at_key(trial, n, k.t[n])));
        }
    }
}

TEST(Continuity, NegatesOnlyWherePreviousDotIsNegative) {
    std::mt19937_64 rng(15);
    const qbtest::Keys k = qbtest::random_keys(rng, 50);
    auto q = continuous(k);
    for (std::size_t i = 1; i < q.size(); ++i) EXPECT_GE(dot4(q[i - 1], q[i]), 0.0) << i;
    const Quat<double> first = normalized(k.quat(0));
    EXPECT_TRUE(SameQuat(q[0], first, 1e-15, "first key keeps its sign"));
}
