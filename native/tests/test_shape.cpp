// Segment kinds, run ends and prescribed velocities (MATH.md, "Segments" and
// "Ends"), over many random keys.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "helpers.hpp"
#include "quatbezier/curve.hpp"
#include "quatbezier/errors.hpp"

using namespace quatbezier;
using qbtest::SameRotation;
using qbtest::SameVec;

namespace {

Vec3<double> omega_at(const Curve& c, double t) {
    double w[3];
    c.angular_velocity(&t, 1, w);
    return Vec3<double>(w[0], w[1], w[2]);
}

Quat<double> value_at(const Curve& c, double t) {
    double q[4];
    c.evaluate(&t, 1, q);
    return load_wxyz<double>(q);
}

double before(double t) { return std::nextafter(t, -std::numeric_limits<double>::infinity()); }

const Vec3<double> kStill(0, 0, 0);

}  // namespace

TEST(Shape, EaseStartsAndEndsEveryRunAtRest) {
    std::mt19937_64 rng(31);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 6, 2.0);
        CurveShape shape;
        shape.ends = Ends::Ease;
        shape.segments = std::vector<SegmentKind>{SegmentKind::Bezier, SegmentKind::Squad, SegmentKind::Constant,
                                                  SegmentKind::Bezier, SegmentKind::Squad};
        const Curve c(k.t.data(), k.q.data(), k.size(), Interpolation::Bezier, shape);
        const std::string where = "trial " + std::to_string(trial);
        EXPECT_TRUE(SameVec(omega_at(c, k.t[0]), kStill, 1e-12, where + " first key"));
        EXPECT_TRUE(SameVec(omega_at(c, before(k.t[2])), kStill, 1e-9, where + " into the constant segment"));
        EXPECT_TRUE(SameVec(omega_at(c, k.t[3]), kStill, 1e-12, where + " out of the constant segment"));
        EXPECT_TRUE(SameVec(omega_at(c, before(k.t[5])), kStill, 1e-9, where + " last key"));
        for (std::size_t i = 0; i < k.size(); ++i) {
            EXPECT_TRUE(SameRotation(value_at(c, k.t[i]), k.quat(i), 1e-12, qbtest::at_key(trial, i, k.t[i])));
        }
    }
}

TEST(Shape, ConstantSegmentsHoldTheirFirstKeyAndJumpAtTheNext) {
    std::mt19937_64 rng(32);
    const qbtest::Keys k = qbtest::random_keys(rng, 3, 2.0);
    CurveShape shape;
    shape.segments.assign(2, SegmentKind::Constant);
    const Curve c(k.t.data(), k.q.data(), k.size(), Interpolation::Slerp, shape);
    for (double u : {0.0, 0.3, 0.999999}) {
        const double t = k.t[0] + u * (k.t[1] - k.t[0]);
        EXPECT_TRUE(SameRotation(value_at(c, t), k.quat(0), 1e-15, "held"));
        EXPECT_TRUE(SameVec(omega_at(c, t), kStill, 0.0, "still"));
    }
    EXPECT_TRUE(SameRotation(value_at(c, k.t[1]), k.quat(1), 1e-15, "jumped"));
    EXPECT_TRUE(SameRotation(value_at(c, before(k.t[2])), k.quat(1), 1e-15, "held to the last key"));
    EXPECT_TRUE(SameRotation(value_at(c, k.t[2]), k.quat(2), 1e-15, "the last key"));
}

TEST(Shape, PrescribedVelocitiesAreTakenOnTheirOwnSide) {
    std::mt19937_64 rng(33);
    std::normal_distribution<double> n(0.0, 0.1);
    for (Interpolation mode : {Interpolation::Bezier, Interpolation::Squad}) {
        for (int trial = 0; trial < 100; ++trial) {
            const qbtest::Keys k = qbtest::random_keys(rng, 5, 1.5);
            const double nan = std::numeric_limits<double>::quiet_NaN();
            std::vector<double> left(15, nan), right(15, nan);
            const std::size_t key = 1 + static_cast<std::size_t>(trial % 3);
            const Vec3<double> wl(n(rng), n(rng), n(rng)), wr(n(rng), n(rng), n(rng));
            for (int c = 0; c < 3; ++c) {
                left[3 * key + c] = wl[c];
                right[3 * key + c] = wr[c];
            }
            CurveShape shape;
            shape.velocity_left = left.data();
            shape.velocity_right = right.data();
            const Curve c(k.t.data(), k.q.data(), k.size(), mode, shape);
            const std::string where = std::string(interpolation_name(mode)) + " trial " + std::to_string(trial);
            EXPECT_TRUE(SameVec(omega_at(c, k.t[key]), wr, 1e-10, where + " leaving"));
            EXPECT_TRUE(SameVec(omega_at(c, before(k.t[key])), wl, 1e-7, where + " arriving"));
        }
    }
}

TEST(Shape, ShapeErrorsNameTheArgument) {
    const double t[3] = {0, 1, 2};
    const double q[12] = {1, 0, 0, 0, 0.9, 0.1, 0, 0, 0.8, 0.2, 0.1, 0};
    CurveShape shape;
    shape.segments.assign(1, SegmentKind::Bezier);
    EXPECT_THROW(Curve(t, q, 3, Interpolation::Bezier, shape), InputError);
    const double inf = std::numeric_limits<double>::infinity();
    const double v[9] = {0, 0, 0, inf, 0, 0, 0, 0, 0};
    CurveShape bad;
    bad.velocity_left = v;
    try {
        Curve(t, q, 3, Interpolation::Bezier, bad);
        FAIL() << "an infinite velocity was accepted";
    } catch (const InputError& e) {
        EXPECT_NE(std::string(e.what()).find("velocity_left[1]"), std::string::npos) << e.what();
    }
    EXPECT_THROW(parse_ends("flat"), InputError);
}

// Each kind has its own segment type, and a curve of one kind evaluates with
// that type fixed for the whole call, a mixed one segment by segment: both
// must give a segment what a curve of that kind alone gives it wherever its
// construction sees the same neighbours (slerp: always; Bezier and squad:
// when the neighbouring segments are linked in both).
TEST(Shape, MixedCurvesEvaluateEachSegmentAsACurveOfItsKindAlone) {
    std::mt19937_64 rng(47);
    const std::vector<SegmentKind> kinds{SegmentKind::Slerp, SegmentKind::Bezier, SegmentKind::Bezier,
                                         SegmentKind::Bezier, SegmentKind::Squad, SegmentKind::Squad,
                                         SegmentKind::Squad, SegmentKind::Slerp};
    for (int trial = 0; trial < 100; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, kinds.size() + 1, 2.0);
        CurveShape shape;
        shape.segments = kinds;
        const Curve mixed(k.t.data(), k.q.data(), k.size(), Interpolation::Bezier, shape);
        const Curve slerp(k.t.data(), k.q.data(), k.size(), Interpolation::Slerp);
        const Curve bezier(k.t.data(), k.q.data(), k.size(), Interpolation::Bezier);
        const Curve squad(k.t.data(), k.q.data(), k.size(), Interpolation::Squad);
        // segment -> the uniform curve that must agree there
        const std::pair<std::size_t, const Curve*> same[] = {{0, &slerp}, {2, &bezier}, {5, &squad}, {7, &slerp}};
        for (const auto& [seg, alone] : same) {
            for (double f : {0.0, 0.25, 0.5, 0.9}) {
                const double t = k.t[seg] + f * (k.t[seg + 1] - k.t[seg]);
                const std::string where = "trial " + std::to_string(trial) + " segment " + std::to_string(seg) +
                                          " at " + std::to_string(f);
                EXPECT_TRUE(SameRotation(value_at(mixed, t), value_at(*alone, t), 1e-14, where));
                EXPECT_TRUE(SameVec(omega_at(mixed, t), omega_at(*alone, t), 1e-14, where));
                double q[4], w[3];
                mixed.evaluate_with_velocity(&t, 1, q, w);
                EXPECT_TRUE(SameRotation(load_wxyz<double>(q), value_at(*alone, t), 1e-12, where + " (with velocity)"));
                EXPECT_TRUE(SameVec(Vec3<double>(w[0], w[1], w[2]), omega_at(*alone, t), 1e-14,
                                    where + " (with velocity)"));
            }
        }
        EXPECT_EQ(mixed.segment_kinds(), kinds);
    }
}
