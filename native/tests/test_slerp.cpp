// slerp, its precomputed Arc and its derivative, log/exp: one templated body
// per precision with its own tolerance (as RTM and Sophus do).
#include <gtest/gtest.h>

#include "helpers.hpp"
#include "quatbezier/logexp.hpp"
#include "quatbezier/slerp.hpp"

using namespace quatbezier;
using qbtest::random_quat;

template <typename T>
struct Tol;
template <>
struct Tol<float> {
    static constexpr float value = 2e-6f;
};
template <>
struct Tol<double> {
    static constexpr double value = 1e-14;
};

template <typename T>
class SlerpTyped : public ::testing::Test {};
using Precisions = ::testing::Types<float, double>;
TYPED_TEST_SUITE(SlerpTyped, Precisions);

template <typename T>
T max_diff(const Quat<T>& a, const Quat<T>& b) {
    return std::fmax(std::fmax(std::fabs(a.w - b.w), std::fabs(a.x - b.x)),
                     std::fmax(std::fabs(a.y - b.y), std::fabs(a.z - b.z)));
}

TYPED_TEST(SlerpTyped, EndpointsUnitNormAndConstantSpeed) {
    using T = TypeParam;
    const T tol = Tol<T>::value;
    std::mt19937_64 rng(1);
    for (int trial = 0; trial < 2000; ++trial) {
        const Quat<T> p = random_quat<T>(rng);
        Quat<T> r = random_quat<T>(rng);
        if (dot4(p, r) < T(0)) r = -r;  // continuous keys, as the curves use it
        const T theta = sphere_angle(p, r);
        EXPECT_LE(max_diff(slerp(p, r, T(0)), p), 4 * tol) << "trial " << trial;
        EXPECT_LE(max_diff(slerp(p, r, T(1)), r), 8 * tol) << "trial " << trial;
        for (T u : {T(0.1), T(0.25), T(0.5), T(0.9)}) {
            const Quat<T> s = slerp(p, r, u);
            EXPECT_NEAR(norm4(s), T(1), 4 * tol);
            // constant angular speed along the arc
            EXPECT_NEAR(sphere_angle(p, s), u * theta, 16 * tol) << "trial " << trial << " u " << u;
            EXPECT_NEAR(sphere_angle(s, r), (1 - u) * theta, 16 * tol);
        }
    }
}

TYPED_TEST(SlerpTyped, LogExpRoundTrip) {
    using T = TypeParam;
    const T tol = Tol<T>::value;
    std::mt19937_64 rng(2);
    for (int trial = 0; trial < 2000; ++trial) {
        const Quat<T> q = random_quat<T>(rng);  // any sign: principal log on S3
        const Quat<T> back = exp_rotvec(log_rotvec(q));
        EXPECT_LE(max_diff(back, q), 16 * tol) << "trial " << trial;
    }
    // tiny rotation vectors keep their relative precision
    for (T a : {T(1e-3), T(1e-6), T(1e-9), T(1e-20)}) {
        const Vec3<T> v(a, -2 * a, 3 * a);
        const Vec3<T> back = log_rotvec(exp_rotvec(v));
        EXPECT_NEAR(back.x / v.x, T(1), 8 * tol) << a;
        EXPECT_NEAR(back.z / v.z, T(1), 8 * tol) << a;
    }
}

TEST(Slerp, TinyArcsKeepFullPrecision) {
    // Two keys 1e-9 rad apart: the angle-based formula must agree with the
    // exact rotation q exp(u v), not lose digits as acos(dot) would.
    std::mt19937_64 rng(3);
    for (int trial = 0; trial < 200; ++trial) {
        const Quat<double> p = random_quat(rng);
        const Vec3<double> v(1e-9, -2e-9, 0.5e-9);
        const Quat<double> r = p * exp_rotvec(v);
        for (double u : {0.0, 0.3, 0.7, 1.0}) {
            const Quat<double> want = p * exp_rotvec(v * u);
            EXPECT_TRUE(qbtest::SameQuat(slerp(p, r, u), want, 1e-15, "tiny arc"));
        }
    }
}

TEST(Slerp, DegenerateArcsStayUnit) {
    std::mt19937_64 rng(4);
    for (int trial = 0; trial < 200; ++trial) {
        const Quat<double> p = random_quat(rng);
        for (const Quat<double>& r : {p, -p}) {
            for (double u : {0.0, 0.25, 0.5, 1.0}) {
                const Quat<double> s = slerp(p, r, u);
                ASSERT_TRUE(all_finite(s));
                EXPECT_NEAR(norm4(s), 1.0, 1e-15);
            }
        }
        EXPECT_TRUE(qbtest::SameQuat(slerp(p, p, 0.5), p, 1e-15, "identical end points"));
        EXPECT_TRUE(qbtest::SameQuat(slerp(p, -p, 1.0), -p, 1e-15, "antipodal end points"));
    }
}

TEST(Slerp, ShortWayFlipsTheSecondQuaternion) {
    std::mt19937_64 rng(5);
    for (int trial = 0; trial < 500; ++trial) {
        const Quat<double> p = random_quat(rng), r = random_quat(rng);
        const Quat<double> rr = dot4(p, r) < 0 ? -r : r;
        const Quat<double> s = slerp_short(p * 3.0, r * 0.5, 0.4);
        EXPECT_TRUE(qbtest::SameQuat(s, slerp(p, rr, 0.4), 1e-14, "short way"));
        // the short way never turns more than 180 degrees
        EXPECT_LE(sphere_angle(p, slerp_short(p, r, 1.0)), kPi<double>() / 2 + 1e-12);
    }
}

TEST(Slerp, ArcMatchesSlerpAndItsDerivative) {
    std::mt19937_64 rng(6);
    for (int trial = 0; trial < 500; ++trial) {
        const Quat<double> p = random_quat(rng);
        Quat<double> r = random_quat(rng);
        if (dot4(p, r) < 0) r = -r;
        const Arc<double> arc(p, r);
        for (double u : {0.0, 0.2, 0.6, 1.0}) {
            EXPECT_TRUE(qbtest::SameQuat(arc.at(u), slerp(p, r, u), 1e-15, "arc"));
            const double h = 1e-6;
            const Quat<double> fd = (arc.at(u + h) - arc.at(u - h)) * (1.0 / (2 * h));
            EXPECT_TRUE(qbtest::SameQuat(arc.derivative(u), fd, 1e-8, "arc derivative"));
        }
    }
}

TEST(Slerp, JetDerivativeMatchesFiniteDifferences) {
    // slerp(p(s), r(s), u(s)) with end points moving along random arcs.
    std::mt19937_64 rng(7);
    for (int trial = 0; trial < 500; ++trial) {
        const Arc<double> pa(random_quat(rng), random_quat(rng));
        const Quat<double> r0 = random_quat(rng);
        Quat<double> r1 = random_quat(rng);
        if (dot4(r0, r1) < 0) r1 = -r1;
        const Arc<double> ra(r0, r1);
        auto u_of = [](double s) { return 0.2 + 0.5 * s * s; };
        auto value = [&](double s) { return slerp(pa.at(s), ra.at(s), u_of(s)); };
        for (double s : {0.1, 0.5, 0.9}) {
            const QuatJet<double> p{pa.at(s), pa.derivative(s)}, r{ra.at(s), ra.derivative(s)};
            const QuatJet<double> j = slerp_jet(p, r, u_of(s), s);
            EXPECT_TRUE(qbtest::SameQuat(j.v, value(s), 1e-14, "jet value"));
            const double h = 1e-6;
            const Quat<double> fd = (value(s + h) - value(s - h)) * (1.0 / (2 * h));
            EXPECT_TRUE(qbtest::SameQuat(j.d, fd, 1e-7, "jet derivative"));
        }
    }
}

TEST(Slerp, JetAtCoincidentEndPointsIsTheChordDerivative) {
    std::mt19937_64 rng(8);
    const Quat<double> p = random_quat(rng);
    const Quat<double> dp = perpendicular(p), dr = -0.5 * perpendicular(p);
    const QuatJet<double> j = slerp_jet<double>({p, dp}, {p, dr}, 0.25, 1.0);
    EXPECT_TRUE(qbtest::SameQuat(j.v, p, 1e-15, "value"));
    EXPECT_TRUE(qbtest::SameQuat(j.d, 0.75 * dp + 0.25 * dr, 1e-15, "derivative"));
}
