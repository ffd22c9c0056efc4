// Broken contracts raise InputError with a message naming the index.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "quatbezier/curve.hpp"
#include "quatbezier/errors.hpp"

using namespace quatbezier;

namespace {

std::string error_of(const std::function<void()>& f) {
    try {
        f();
    } catch (const InputError& e) {
        return e.what();
    }
    return "<no error>";
}

const double kNan = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

}  // namespace

TEST(Errors, KeysAreChecked) {
    const double t3[] = {0, 1, 2};
    const double q3[] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    auto build = [](const double* t, const double* q, std::size_t n) {
        return [=] { Curve c(t, q, n, Interpolation::Bezier); };
    };
    EXPECT_NE(error_of(build(t3, q3, 0)).find("no keys"), std::string::npos);

    const double tn[] = {0, kNan, 2};
    EXPECT_NE(error_of(build(tn, q3, 3)).find("key_times[1] is nan"), std::string::npos);

    const double ti[] = {0, 1, kInf};
    EXPECT_NE(error_of(build(ti, q3, 3)).find("key_times[2] is inf"), std::string::npos);

    const double qn[] = {1, 0, 0, 0, 1, 0, kNan, 0, 1, 0, 0, 0};
    EXPECT_NE(error_of(build(t3, qn, 3)).find("key_quats[1] = (1, 0, nan, 0) is not finite"), std::string::npos);

    const double qz[] = {1, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0};
    EXPECT_NE(error_of(build(t3, qz, 3)).find("key_quats[2] = (0, 0, 0, 0) has zero length"), std::string::npos);

    const double td[] = {0, 10, 10};
    EXPECT_NE(error_of(build(td, q3, 3)).find("key_times[2] = 10 is not after key_times[1] = 10"), std::string::npos);

    const double tg[] = {0, 5e-324, 1};
    EXPECT_NE(error_of(build(tg, q3, 3)).find("key_times[1] - key_times[0] = 5e-324 frames cannot be divided by"), std::string::npos);

    const double tb[] = {0, 10.0000001, 10};
    EXPECT_NE(error_of(build(tb, q3, 3)).find("key_times[2] = 10 is not after key_times[1] = 10.0000001"), std::string::npos);
}

// A segment kind outside the four (a C++ caller's cast) is refused before it
// can index the per-kind arrays.
TEST(Errors, SegmentKindsAreChecked) {
    const double t3[] = {0, 1, 2};
    const double q3[] = {1, 0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0};
    CurveShape shape;
    shape.segments = {SegmentKind::Slerp, static_cast<SegmentKind>(7)};
    EXPECT_NE(error_of([&] { Curve c(t3, q3, 3, Interpolation::Bezier, shape); })
                  .find("segments[1] = 7 is not a segment kind"),
              std::string::npos);
}

TEST(Errors, SampleTimesAndNamesAreChecked) {
    const double t[] = {0, 1};
    const double q[] = {1, 0, 0, 0, 0, 1, 0, 0};
    const Curve c(t, q, 2, Interpolation::Slerp);
    const double s[] = {0.5, 0.25, kNan};
    double out[12];
    EXPECT_NE(error_of([&] { c.evaluate(s, 3, out); }).find("times[2] is nan"), std::string::npos);
    EXPECT_NE(error_of([&] { c.angular_velocity(s, 3, out); }).find("times[2] is nan"), std::string::npos);
    EXPECT_NE(error_of([] { parse_interpolation("cubic"); }).find("unknown interpolation 'cubic'"), std::string::npos);
    EXPECT_EQ(parse_interpolation("BEZIER"), Interpolation::Bezier);
}

TEST(Errors, HugeFiniteComponentsAreNormalisedNotOverflowed) {
    const double t[] = {0, 1};
    const double q[] = {1e300, 0, 0, 0, 0, 1e300, 1e300, 0};
    const Curve c(t, q, 2, Interpolation::Bezier);
    const double s[] = {0.5};
    double out[4];
    c.evaluate(s, 1, out);
    for (double v : out) EXPECT_TRUE(std::isfinite(v));
    EXPECT_NEAR(out[0] * out[0] + out[1] * out[1] + out[2] * out[2] + out[3] * out[3], 1.0, 1e-12);
}
