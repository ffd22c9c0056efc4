// Property tests of the three curves over many random keys (MATH.md,
// "Properties every mode must show").
#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>

#include "helpers.hpp"
#include "quatbezier/curve.hpp"
#include "quatbezier/logexp.hpp"

using namespace quatbezier;
using qbtest::SameQuat;
using qbtest::SameRotation;
using qbtest::SameVec;

namespace {

const Interpolation kModes[] = {Interpolation::Slerp, Interpolation::Bezier, Interpolation::Squad};

Curve make(const qbtest::Keys& k, Interpolation mode) {
    return Curve(k.t.data(), k.q.data(), k.size(), mode);
}

std::vector<Quat<double>> eval(const Curve& c, const std::vector<double>& t, unsigned threads = 0) {
    std::vector<double> out(4 * t.size());
    c.evaluate(t.data(), t.size(), out.data(), threads);
    std::vector<Quat<double>> q(t.size());
    for (std::size_t i = 0; i < t.size(); ++i) q[i] = load_wxyz<double>(&out[4 * i]);
    return q;
}

std::vector<Vec3<double>> omega(const Curve& c, const std::vector<double>& t) {
    std::vector<double> out(3 * t.size());
    c.angular_velocity(t.data(), t.size(), out.data());
    std::vector<Vec3<double>> w(t.size());
    for (std::size_t i = 0; i < t.size(); ++i) w[i] = Vec3<double>(out[3 * i], out[3 * i + 1], out[3 * i + 2]);
    return w;
}

/// Dense sorted samples over the keys, with some before and after.
std::vector<double> dense(const qbtest::Keys& k, std::size_t per_segment = 7) {
    std::vector<double> t;
    t.push_back(k.t.front() - 3.0);
    for (std::size_t i = 0; i + 1 < k.size(); ++i) {
        for (std::size_t j = 0; j < per_segment; ++j) {
            t.push_back(k.t[i] + (k.t[i + 1] - k.t[i]) * static_cast<double>(j) / static_cast<double>(per_segment));
        }
    }
    t.push_back(k.t.back());
    t.push_back(k.t.back() + 2.5);
    return t;
}

std::string where(Interpolation m, int trial) {
    return std::string(interpolation_name(m)) + " trial " + std::to_string(trial);
}

}  // namespace

TEST(Curve, PassesThroughEveryKeyWithUnitNorm) {
    std::mt19937_64 rng(21);
    for (int trial = 0; trial < 300; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 2 + trial % 12);
        for (Interpolation mode : kModes) {
            const Curve c = make(k, mode);
            const auto q = eval(c, k.t);
            for (std::size_t i = 0; i < k.size(); ++i) {
                EXPECT_TRUE(SameRotation(q[i], k.quat(i), 1e-12,
                                         where(mode, trial) + " " + qbtest::at_key(trial, i, k.t[i])));
            }
            for (const auto& s : eval(c, dense(k))) EXPECT_NEAR(norm4(s), 1.0, 1e-12);
        }
    }
}

TEST(Curve, OutputIsContinuousWithoutSignFlips) {
    std::mt19937_64 rng(22);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 10, 3.0);  // steps up to 172 degrees
        for (Interpolation mode : kModes) {
            const auto q = eval(make(k, mode), dense(k, 40));
            for (std::size_t i = 1; i < q.size(); ++i) {
                ASSERT_GT(dot4(q[i - 1], q[i]), 0.0) << where(mode, trial) << " sample " << i;
            }
        }
    }
}

TEST(Curve, LeftInvariance) {
    std::mt19937_64 rng(23);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 8);
        const Quat<double> r = qbtest::random_quat(rng);
        qbtest::Keys rk = k;
        for (std::size_t i = 0; i < k.size(); ++i) store_wxyz(r * k.quat(i), &rk.q[4 * i]);
        const auto t = dense(k);
        for (Interpolation mode : kModes) {
            const auto a = eval(make(k, mode), t), b = eval(make(rk, mode), t);
            for (std::size_t i = 0; i < t.size(); ++i) {
                ASSERT_TRUE(SameRotation(b[i], r * a[i], 1e-11, where(mode, trial)));
            }
        }
    }
}

TEST(Curve, TimeReversalReversesTheCurve) {
    std::mt19937_64 rng(24);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 9);
        qbtest::Keys rev;
        for (std::size_t i = k.size(); i-- > 0;) {
            rev.t.push_back(-k.t[i]);
            for (int c = 0; c < 4; ++c) rev.q.push_back(k.q[4 * i + c]);
        }
        const auto t = dense(k);
        std::vector<double> tr(t.size());
        std::transform(t.begin(), t.end(), tr.begin(), [](double x) { return -x; });
        for (Interpolation mode : kModes) {
            const auto a = eval(make(k, mode), t), b = eval(make(rev, mode), tr);
            for (std::size_t i = 0; i < t.size(); ++i) {
                ASSERT_TRUE(SameRotation(a[i], b[i], 1e-11, where(mode, trial)));
            }
        }
    }
}

TEST(Curve, KeySignsDoNotMatter) {
    // q and -q are one orientation: flipping any key's sign gives the same curve.
    std::mt19937_64 rng(25);
    std::bernoulli_distribution flip(0.5);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 7);
        qbtest::Keys f = k;
        for (std::size_t i = 0; i < k.size(); ++i) {
            if (flip(rng)) {
                for (int c = 0; c < 4; ++c) f.q[4 * i + c] = -f.q[4 * i + c];
            }
        }
        const auto t = dense(k);
        for (Interpolation mode : kModes) {
            const auto a = eval(make(k, mode), t), b = eval(make(f, mode), t);
            for (std::size_t i = 0; i < t.size(); ++i) ASSERT_TRUE(SameRotation(a[i], b[i], 1e-13, where(mode, trial)));
        }
    }
}

TEST(Curve, OneKeyIsConstantAndEndsHold) {
    std::mt19937_64 rng(26);
    const qbtest::Keys one = qbtest::random_keys(rng, 1);
    for (Interpolation mode : kModes) {
        const Curve c = make(one, mode);
        for (const auto& q : eval(c, {-1e6, 0.0, one.t[0], 1e7})) EXPECT_TRUE(SameQuat(q, normalized(one.quat(0)), 1e-15, "one key"));
        for (const auto& w : omega(c, {-3.0, one.t[0], 5.0})) EXPECT_TRUE(SameVec(w, Vec3<double>(0, 0, 0), 0.0, "one key"));
    }
    const qbtest::Keys k = qbtest::random_keys(rng, 5);
    for (Interpolation mode : kModes) {
        const Curve c = make(k, mode);
        const auto q = eval(c, {k.t.front() - 100, k.t.front(), k.t.back(), k.t.back() + 1e-9, k.t.back() + 100});
        EXPECT_TRUE(SameQuat(q[0], q[1], 1e-15, "before the first key"));
        EXPECT_TRUE(SameQuat(q[3], q[2], 1e-12, "after the last key"));
        EXPECT_TRUE(SameQuat(q[4], q[2], 1e-12, "after the last key"));
        const auto w = omega(c, {k.t.front() - 1, k.t.back() + 1});
        EXPECT_TRUE(SameVec(w[0], Vec3<double>(0, 0, 0), 0.0, "held before"));
        EXPECT_TRUE(SameVec(w[1], Vec3<double>(0, 0, 0), 0.0, "held after"));
    }
}

TEST(Curve, TwoKeysBezierAndSquadEqualSlerp) {
    std::mt19937_64 rng(27);
    for (int trial = 0; trial < 200; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 2, 3.1);
        const auto t = dense(k, 25);
        const auto s = eval(make(k, Interpolation::Slerp), t);
        const auto b = eval(make(k, Interpolation::Bezier), t);
        const auto q = eval(make(k, Interpolation::Squad), t);
        for (std::size_t i = 0; i < t.size(); ++i) {
            ASSERT_TRUE(SameRotation(b[i], s[i], 1e-12, "bezier vs slerp, trial " + std::to_string(trial)));
            ASSERT_TRUE(SameRotation(q[i], s[i], 1e-12, "squad vs slerp, trial " + std::to_string(trial)));
        }
    }
}

TEST(Curve, UniformRotationIsReproducedAtIrregularKeyTimes) {
    std::mt19937_64 rng(28);
    for (int trial = 0; trial < 200; ++trial) {
        const Quat<double> q0 = qbtest::random_quat(rng);
        const Vec3<double> w = log_rotvec(qbtest::random_step(rng, 0.6));  // rad per frame
        qbtest::Keys k = qbtest::random_keys(rng, 10);                     // for the times
        for (std::size_t i = 0; i < k.size(); ++i) store_wxyz(q0 * exp_rotvec(w * (k.t[i] - k.t[0])), &k.q[4 * i]);
        const Curve c = make(k, Interpolation::Bezier);
        const auto t = dense(k, 13);
        const auto q = eval(c, t);
        const auto om = omega(c, t);
        for (std::size_t i = 0; i < t.size(); ++i) {
            const double tt = std::clamp(t[i], k.t.front(), k.t.back());
            ASSERT_TRUE(SameRotation(q[i], q0 * exp_rotvec(w * (tt - k.t[0])), 1e-10,
                                     "uniform rotation, trial " + std::to_string(trial)));
            if (t[i] >= k.t.front() && t[i] <= k.t.back()) {
                ASSERT_TRUE(SameVec(om[i], w, 1e-10, "uniform angular velocity"));
            }
        }
    }
}

TEST(Curve, AngularVelocityIsTheExactDerivative) {
    std::mt19937_64 rng(29);
    for (int trial = 0; trial < 100; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 6, 2.0);
        for (Interpolation mode : kModes) {
            const Curve c = make(k, mode);
            for (std::size_t i = 0; i + 1 < k.size(); ++i) {
                for (double f : {0.13, 0.5, 0.87}) {
                    const double t = k.t[i] + f * (k.t[i + 1] - k.t[i]), h = 1e-5;
                    const auto q = eval(c, {t - h, t, t + h});
                    // body frame: q(t+h) = q(t) exp(w h)  =>  w = log(q(t-h)^-1 q(t+h)) / 2h
                    const Vec3<double> fd = log_rotvec(glm::conjugate(q[0]) * q[2]) * (1.0 / (2 * h));
                    ASSERT_TRUE(SameVec(omega(c, {t})[0], fd, 1e-7 * (1.0 + glm::length(fd)), where(mode, trial)));
                }
            }
        }
    }
}

TEST(Curve, ValueWithVelocityMatchesEvaluateAndAngularVelocity) {
    // The one-pass call the add-on writes keys from: same orientations (the
    // jet's value, a few ulps from evaluate()'s), same velocities, same holds
    // outside the keys, also with one key and on several threads.
    std::mt19937_64 rng(35);
    for (int trial = 0; trial < 50; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, trial == 0 ? 1 : 2 + trial % 9, 2.5);
        for (Interpolation mode : kModes) {
            const Curve c = make(k, mode);
            const auto t = dense(k, 11);
            std::vector<double> q(4 * t.size()), w(3 * t.size());
            c.evaluate_with_velocity(t.data(), t.size(), q.data(), w.data(), 1 + trial % 3);
            const auto qe = eval(c, t);
            const auto we = omega(c, t);
            for (std::size_t i = 0; i < t.size(); ++i) {
                ASSERT_TRUE(SameQuat(load_wxyz<double>(&q[4 * i]), qe[i], 2e-15, where(mode, trial)));
                ASSERT_TRUE(SameVec(Vec3<double>(w[3 * i], w[3 * i + 1], w[3 * i + 2]), we[i], 0.0, where(mode, trial)));
            }
        }
    }
}

TEST(Curve, BezierIsC1InTimeAtInteriorKeys) {
    std::mt19937_64 rng(30);
    for (int trial = 0; trial < 300; ++trial) {
        const qbtest::Keys k = qbtest::random_keys(rng, 8, 2.0);
        const Curve c = make(k, Interpolation::Bezier);
        for (std::size_t i = 1; i + 1 < k.size(); ++i) {
            const double left = std::nextafter(k.t[i], -1e300);
            const auto w = omega(c, {left, k.t[i]});
            ASSERT_TRUE(SameVec(w[0], w[1], 1e-9 * (1.0 + glm::length(w[1])), qbtest::at_key(trial, i, k.t[i])));
        }
    }
}

TEST(Curve, SquadIsC1OnlyForUniformSpacing) {
    std::mt19937_64 rng(31);
    double worst_uniform = 0, worst_irregular = 0;
    for (int trial = 0; trial < 100; ++trial) {
        qbtest::Keys k = qbtest::random_keys(rng, 6, 1.5);
        for (bool uniform : {true, false}) {
            if (uniform) {
                for (std::size_t i = 0; i < k.size(); ++i) k.t[i] = 1.5 * static_cast<double>(i);
            } else {
                for (std::size_t i = 0; i < k.size(); ++i) k.t[i] = static_cast<double>(i * i);
            }
            const Curve c = make(k, Interpolation::Squad);
            for (std::size_t i = 1; i + 1 < k.size(); ++i) {
                const auto w = omega(c, {std::nextafter(k.t[i], -1e300), k.t[i]});
                const double jump = glm::length(w[0] - w[1]) / (1e-9 + glm::length(w[1]));
                (uniform ? worst_uniform : worst_irregular) = std::max(uniform ? worst_uniform : worst_irregular, jump);
            }
        }
    }
    EXPECT_LT(worst_uniform, 1e-8);
    EXPECT_GT(worst_irregular, 1e-2);  // documented limitation: it is not C1 in time
}

TEST(Curve, SortedAndShuffledTimesGiveTheSameResult) {
    std::mt19937_64 rng(32);
    const qbtest::Keys k = qbtest::random_keys(rng, 300);
    std::vector<double> t = dense(k, 5);
    std::vector<double> shuffled = t;
    std::shuffle(shuffled.begin(), shuffled.end(), rng);
    for (Interpolation mode : kModes) {
        const Curve c = make(k, mode);
        const auto a = eval(c, t, 1);
        const auto b = eval(c, shuffled, 1);
        std::vector<std::size_t> idx(t.size());
        for (std::size_t i = 0; i < t.size(); ++i) {
            idx[i] = static_cast<std::size_t>(std::find(t.begin(), t.end(), shuffled[i]) - t.begin());
            ASSERT_TRUE(SameQuat(b[i], a[idx[i]], 0.0, "shuffled sample " + std::to_string(i)));
        }
    }
}

TEST(Curve, ThreadsDoNotChangeTheResult) {
    std::mt19937_64 rng(33);
    const qbtest::Keys k = qbtest::random_keys(rng, 1000);
    std::vector<double> t(200000);
    std::uniform_real_distribution<double> u(k.t.front() - 5, k.t.back() + 5);
    for (auto& x : t) x = u(rng);
    std::sort(t.begin(), t.end());
    for (Interpolation mode : kModes) {
        const Curve c = make(k, mode);
        const auto one = eval(c, t, 1), many = eval(c, t, 4);
        for (std::size_t i = 0; i < t.size(); ++i) ASSERT_TRUE(SameQuat(many[i], one[i], 0.0, "sample " + std::to_string(i)));
    }
}

TEST(Curve, OneSidedVelocitiesAtRepeatedKeys) {
    // Holds (equal consecutive keys) make control points coincide; the
    // derivative must still be right at the very ends of segments (u = 0, 1).
    std::mt19937_64 rng(34);
    for (int trial = 0; trial < 100; ++trial) {
        const qbtest::Keys base = qbtest::random_keys(rng, 3, 1.5);
        qbtest::Keys k;
        for (std::size_t i : {0u, 0u, 1u, 1u, 2u, 2u}) {
            k.t.push_back(k.t.empty() ? 0.0 : k.t.back() + 1.0 + 0.5 * static_cast<double>(i));
            for (int c = 0; c < 4; ++c) k.q.push_back(base.q[4 * i + c]);
        }
        for (Interpolation mode : kModes) {
            const Curve c = make(k, mode);
            for (std::size_t i = 0; i < k.size(); ++i) {
                const double t = k.t[i], h = 1e-6;
                const auto q = eval(c, {t - h, t, t + h});
                const Vec3<double> back = log_rotvec(glm::conjugate(q[0]) * q[1]) * (1.0 / h);
                const Vec3<double> fwd = log_rotvec(glm::conjugate(q[1]) * q[2]) * (1.0 / h);
                const auto w = omega(c, {std::nextafter(t, -1e300), t});
                const std::string at = where(mode, trial) + " " + qbtest::at_key(trial, i, t);
                if (i > 0) {
                    ASSERT_TRUE(SameVec(w[0], back, 1e-5 * (1 + glm::length(back)), at + " left"));
                }
                if (i + 1 < k.size()) {
                    ASSERT_TRUE(SameVec(w[1], fwd, 1e-5 * (1 + glm::length(fwd)), at + " right"));
                }
            }
        }
    }
}
