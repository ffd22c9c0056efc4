// The Python module `quatbezier`: the only file that knows pybind11.
//
// Arrays in and out are float64 NumPy arrays of quaternion rows in
// (w, x, y, z) order -- the order of Blender and mathutils, NOT scipy's
// (x, y, z, w). Inputs may be any array-like (lists, float32 arrays, ...):
// they are converted, checked, and bad input raises ValueError naming the
// argument and the key or sample index. The loops run without the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cctype>
#include <sstream>
#include <string>
#include <vector>

#include "quatbezier/curve.hpp"
#include "quatbezier/errors.hpp"
#include "quatbezier/reduce.hpp"

namespace py = pybind11;
namespace qb = quatbezier;

namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

std::string shape_text(const Array& a) {
    std::ostringstream s;
    s << "(";
    for (py::ssize_t i = 0; i < a.ndim(); ++i) s << (i ? ", " : "") << a.shape(i);
    s << (a.ndim() == 1 ? ",)" : ")");
    return s.str();
}

Array to_array(const py::object& obj, const char* name) {
    if (obj.is_none()) throw qb::InputError(std::string(name) + " is None: expected an array");
    Array a = Array::ensure(obj);
    if (!a) {
        throw qb::InputError(std::string(name) + " cannot be read as an array of numbers (got " +
                             std::string(py::str(py::type::handle_of(obj).attr("__name__"))) +
                             ")");
    }
    return a;
}

/// (N, 4) quaternion rows; N may be 0 only if allow_empty.
Array quat_rows(const py::object& obj, const char* name) {
    Array a = to_array(obj, name);
    if (a.size() == 0) return Array(std::vector<py::ssize_t>{0, 4});
    if (a.ndim() != 2 || a.shape(1) != 4) {
        throw qb::InputError(std::string(name) + " must have shape (N, 4) with rows (w, x, y, z), got " +
                             shape_text(a));
    }
    return a;
}

struct Keys {
    Array times, quats;
    std::size_t n;
};

Keys keys_from(const py::object& key_times, const py::object& key_quats) {
    Keys k{to_array(key_times, "key_times"), quat_rows(key_quats, "key_quats"), 0};
    k.n = static_cast<std::size_t>(k.quats.shape(0));
    if (k.n == 0) throw qb::InputError("no keys: key_quats is empty (need at least one key)");
    if (k.times.ndim() != 1 || static_cast<std::size_t>(k.times.shape(0)) != k.n) {
        throw qb::InputError("key_times must have shape (" + std::to_string(k.n) +
                             ",) to match the " + std::to_string(k.n) +
                             " rows of key_quats, got " + shape_text(k.times));
    }
    return k;
}

/// Output of shape times.shape + (width,).
Array output_for(const Array& times, py::ssize_t width) {
    std::vector<py::ssize_t> shape(times.shape(), times.shape() + times.ndim());
    shape.push_back(width);
    return Array(shape);
}

Array evaluate_curve(const qb::Curve& c, const py::object& times_obj) {
    const Array t = to_array(times_obj, "times");
    Array out = output_for(t, 4);
    const double* tp = t.data();
    double* op = out.mutable_data();
    const auto m = static_cast<std::size_t>(t.size());
    {
        py::gil_scoped_release nogil;
        c.evaluate(tp, m, op);
    }
    return out;
}

Array velocity_curve(const qb::Curve& c, const py::object& times_obj) {
    const Array t = to_array(times_obj, "times");
    Array out = output_for(t, 3);
    const double* tp = t.data();
    double* op = out.mutable_data();
    const auto m = static_cast<std::size_t>(t.size());
    {
        py::gil_scoped_release nogil;
        c.angular_velocity(tp, m, op);
    }
    return out;
}

py::tuple value_and_velocity_curve(const qb::Curve& c, const py::object& times_obj) {
    const Array t = to_array(times_obj, "times");
    Array quats = output_for(t, 4), omega = output_for(t, 3);
    const double* tp = t.data();
    double* qp = quats.mutable_data();
    double* wp = omega.mutable_data();
    const auto m = static_cast<std::size_t>(t.size());
    {
        py::gil_scoped_release nogil;
        c.evaluate_with_velocity(tp, m, qp, wp);
    }
    return py::make_tuple(quats, omega);
}

using Flags = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

/// A (M,) array of numbers, or InputError naming it.
Array vector_of(const py::object& obj, const char* name) {
    Array a = to_array(obj, name);
    if (a.ndim() != 1) throw qb::InputError(std::string(name) + " must have shape (M,), got " + shape_text(a));
    return a;
}

/// A (count, cols) array of numbers, or InputError naming it.
Array rows_of(const py::object& obj, const char* name, py::ssize_t count, py::ssize_t cols) {
    Array a = to_array(obj, name);
    if (a.ndim() != 2 || a.shape(0) != count || a.shape(1) != cols) {
        throw qb::InputError(std::string(name) + " must have shape (" + std::to_string(count) + ", " +
                             std::to_string(cols) + "), got " + shape_text(a));
    }
    return a;
}

/// (m, width) channel rows for m frames of `kind`, or InputError naming them.
Array channel_rows(const py::object& obj, const char* name, py::ssize_t m, py::ssize_t width,
                   const std::string& kind) {
    Array a = to_array(obj, name);
    if (a.ndim() != 2 || a.shape(0) != m || a.shape(1) != width) {
        throw qb::InputError(std::string(name) + " must have shape (" + std::to_string(m) + ", " +
                             std::to_string(width) + ") for " + std::to_string(m) + " frames of " + kind +
                             " channels, got " + shape_text(a));
    }
    return a;
}

/// Candidate keys as Curve.fewest_keys and Curve.midgap_errors take them:
/// frames (M,) and values, slopes_left, slopes_right (M, C) in the channels
/// of `kind`, checked in that order.
struct KeyChannels {
    qb::ChannelLayout layout;
    Array frames, values, left, right;
    py::ssize_t m;
};

KeyChannels key_channels(const py::object& frames_obj, const py::object& values_obj, const py::object& left_obj,
                         const py::object& right_obj, const std::string& kind, const std::string& order) {
    const qb::ChannelLayout layout = qb::parse_layout(kind, order);
    Array frames = vector_of(frames_obj, "frames");
    const auto m = static_cast<py::ssize_t>(frames.shape(0));
    const auto width = static_cast<py::ssize_t>(layout.channels());
    Array values = channel_rows(values_obj, "values", m, width, kind);
    Array left = channel_rows(left_obj, "slopes_left", m, width, kind);
    Array right = channel_rows(right_obj, "slopes_right", m, width, kind);
    return {layout, frames, values, left, right, m};
}

/// A (m,) array of booleans, or InputError naming it.
Flags flags_of(const py::object& obj, const char* name, py::ssize_t m) {
    const Flags a = Flags::ensure(obj);
    if (!a || a.ndim() != 1 || a.shape(0) != m) {
        throw qb::InputError(std::string(name) + " must be a (" + std::to_string(m) + ",) array of booleans");
    }
    return a;
}

/// (kept (K,) int64, slopes_left (M, C), slopes_right (M, C), largest error, the frame where it is).
py::tuple fitted_tuple(const qb::FittedReduction& r, py::ssize_t m, py::ssize_t width) {
    py::array_t<std::int64_t> kept(std::vector<py::ssize_t>{static_cast<py::ssize_t>(r.kept.size())});
    std::copy(r.kept.begin(), r.kept.end(), kept.mutable_data());
    Array left(std::vector<py::ssize_t>{m, width}), right(std::vector<py::ssize_t>{m, width});
    std::copy(r.slopes_left.begin(), r.slopes_left.end(), left.mutable_data());
    std::copy(r.slopes_right.begin(), r.slopes_right.end(), right.mutable_data());
    return py::make_tuple(kept, left, right, r.max_error, r.worst_frame);
}

Array midgap_errors(const qb::Curve& c, const py::object& frames_obj, const py::object& values_obj,
                    const py::object& left_obj, const py::object& right_obj, const std::string& kind,
                    const std::string& order) {
    const KeyChannels k = key_channels(frames_obj, values_obj, left_obj, right_obj, kind, order);
    qb::validate_finite(k.frames.data(), static_cast<std::size_t>(k.m), "frames");
    Array out(std::vector<py::ssize_t>{std::max<py::ssize_t>(k.m - 1, 0)});
    {
        py::gil_scoped_release nogil;
        qb::midgap_errors(c, k.layout, k.frames.data(), k.values.data(), k.left.data(), k.right.data(),
                          static_cast<std::size_t>(k.m), out.mutable_data());
    }
    return out;
}

py::tuple fewest_keys(const qb::Curve& c, const py::object& frames_obj, const py::object& values_obj,
                      const py::object& left_obj, const py::object& right_obj, const py::object& forced_obj,
                      double tolerance, const std::string& kind, const std::string& order, double spacing) {
    const KeyChannels k = key_channels(frames_obj, values_obj, left_obj, right_obj, kind, order);
    const Flags forced = flags_of(forced_obj, "forced", k.m);
    qb::Reduction r;
    {
        py::gil_scoped_release nogil;
        r = qb::reduce_keys(c, k.layout, k.frames.data(), k.values.data(), k.left.data(), k.right.data(),
                            forced.data(), static_cast<std::size_t>(k.m), tolerance, spacing);
    }
    py::array_t<std::int64_t> kept(std::vector<py::ssize_t>{static_cast<py::ssize_t>(r.kept.size())});
    std::copy(r.kept.begin(), r.kept.end(), kept.mutable_data());
    return py::make_tuple(kept, r.max_error);
}

py::tuple fit_keys(const py::object& frames_obj, const py::object& values_obj, const py::object& samples_obj,
                   const py::object& quats_obj, const py::object& sample_values_obj, const py::object& forced_obj,
                   double tolerance, const std::string& kind, const std::string& order) {
    const qb::ChannelLayout layout = qb::parse_layout(kind, order);
    const auto width = static_cast<py::ssize_t>(layout.channels());
    const Array frames = vector_of(frames_obj, "frames"), samples = vector_of(samples_obj, "samples");
    const auto m = static_cast<py::ssize_t>(frames.shape(0)), n = static_cast<py::ssize_t>(samples.shape(0));
    const Array values = rows_of(values_obj, "values", m, width), quats = rows_of(quats_obj, "sample_quats", n, 4),
                sample_values = rows_of(sample_values_obj, "sample_values", n, width);
    const Flags forced = flags_of(forced_obj, "forced", m);
    qb::FittedReduction r;
    {
        py::gil_scoped_release nogil;
        r = qb::fit_keys(layout, frames.data(), values.data(), static_cast<std::size_t>(m), samples.data(),
                         quats.data(), sample_values.data(), static_cast<std::size_t>(n), forced.data(), tolerance);
    }
    return fitted_tuple(r, m, width);
}

py::tuple fit_vector_keys(const py::object& frames_obj, const py::object& values_obj, const py::object& samples_obj,
                          const py::object& sample_values_obj, const py::object& forced_obj,
                          const py::object& preferred_obj, double tolerance) {
    const Array frames = vector_of(frames_obj, "frames"), samples = vector_of(samples_obj, "samples");
    const auto m = static_cast<py::ssize_t>(frames.shape(0)), n = static_cast<py::ssize_t>(samples.shape(0));
    const Array values = to_array(values_obj, "values");
    if (values.ndim() != 2 || values.shape(0) != m || values.shape(1) < 1 || values.shape(1) > 4) {
        throw qb::InputError("values must have shape (" + std::to_string(m) + ", C) with 1 to 4 channels, got " +
                             shape_text(values));
    }
    const auto width = static_cast<py::ssize_t>(values.shape(1));
    const Array sample_values = rows_of(sample_values_obj, "sample_values", n, width);
    const Flags forced = flags_of(forced_obj, "forced", m), preferred = flags_of(preferred_obj, "preferred", m);
    qb::FittedReduction r;
    {
        py::gil_scoped_release nogil;
        r = qb::fit_vector_keys(static_cast<std::size_t>(width), frames.data(), values.data(),
                                static_cast<std::size_t>(m), samples.data(), sample_values.data(),
                                static_cast<std::size_t>(n), forced.data(), preferred.data(), tolerance);
    }
    return fitted_tuple(r, m, width);
}

const char* const kSegmentNames[] = {"constant", "slerp", "bezier", "squad"};

/// Segment kinds from None (every segment of the interpolation), an integer
/// array of codes (0 constant, 1 slerp, 2 bezier, 3 squad) or a sequence of names.
std::vector<qb::SegmentKind> segment_kinds(const py::object& obj, std::size_t n) {
    std::vector<qb::SegmentKind> out;
    if (obj.is_none()) return out;
    auto code = [&](long long c, std::size_t k) {
        if (c < 0 || c > 3) {
            throw qb::InputError("segments[" + std::to_string(k) + "] = " + std::to_string(c) +
                                 " is not a segment kind: expected 0 (constant), 1 (slerp), 2 (bezier) or 3 (squad)");
        }
        out.push_back(static_cast<qb::SegmentKind>(c));
    };
    if (py::isinstance<py::array>(obj) && py::array(obj.cast<py::array>()).dtype().kind() != 'U' &&
        py::array(obj.cast<py::array>()).dtype().kind() != 'O') {
        const auto a = py::array_t<long long, py::array::c_style | py::array::forcecast>::ensure(obj);
        if (!a || a.ndim() != 1) throw qb::InputError("segments must be a 1-D array of segment kinds");
        for (py::ssize_t k = 0; k < a.shape(0); ++k) code(a.data()[k], static_cast<std::size_t>(k));
    } else {
        std::size_t k = 0;
        for (const py::handle item : obj) {
            if (py::isinstance<py::str>(item)) {
                const std::string name = py::str(item);
                std::string low(name);
                for (char& ch : low) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
                long long c = -1;
                for (int i = 0; i < 4; ++i) {
                    if (low == kSegmentNames[i]) c = i;
                }
                if (c < 0) {
                    throw qb::InputError("segments[" + std::to_string(k) + "] = '" + name +
                                         "' is not a segment kind: expected 'constant', 'slerp', 'bezier' or 'squad'");
                }
                code(c, k);
            } else {
                code(item.cast<long long>(), k);
            }
            ++k;
        }
    }
    if (out.size() + 1 != n) {
        throw qb::InputError("segments must give one kind per segment: " + std::to_string(n - 1) + " for " +
                             std::to_string(n) + " keys, got " + std::to_string(out.size()));
    }
    return out;
}

/// (n, 3) velocity rows, or None (then `given` is false: pybind11's empty
/// array still has a data pointer).
Array velocity_rows(const py::object& obj, const char* name, std::size_t n, bool& given) {
    given = !obj.is_none();
    if (!given) return Array(std::vector<py::ssize_t>{0, 3});
    Array a = to_array(obj, name);
    if (a.ndim() != 2 || static_cast<std::size_t>(a.shape(0)) != n || a.shape(1) != 3) {
        throw qb::InputError(std::string(name) + " must have shape (" + std::to_string(n) +
                             ", 3): one angular velocity (x, y, z) per key, NaN for the rule, got " + shape_text(a));
    }
    return a;
}

std::unique_ptr<qb::Curve> make_curve(const py::object& key_times, const py::object& key_quats,
                                      const std::string& interpolation, const py::object& segments = py::none(),
                                      const py::object& velocity_left = py::none(),
                                      const py::object& velocity_right = py::none(),
                                      const std::string& ends = "natural") {
    const qb::Interpolation mode = qb::parse_interpolation(interpolation);
    const Keys k = keys_from(key_times, key_quats);
    qb::CurveShape shape;
    shape.ends = qb::parse_ends(ends);
    shape.segments = segment_kinds(segments, k.n);
    bool has_left = false, has_right = false;
    const Array vl = velocity_rows(velocity_left, "velocity_left", k.n, has_left);
    const Array vr = velocity_rows(velocity_right, "velocity_right", k.n, has_right);
    shape.velocity_left = has_left ? vl.data() : nullptr;
    shape.velocity_right = has_right ? vr.data() : nullptr;
    const double* tp = k.times.data();
    const double* qp = k.quats.data();
    py::gil_scoped_release nogil;
    return std::make_unique<qb::Curve>(tp, qp, k.n, mode, shape);
}

Array rows_copy(const std::vector<qb::Quat<double>>& q) {
    Array out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(q.size()), 4});
    double* p = out.mutable_data();
    for (std::size_t i = 0; i < q.size(); ++i) qb::store_wxyz(q[i], p + 4 * i);
    return out;
}

const char* kOrderNote =
    "Quaternions are rows (w, x, y, z), float64 -- Blender's order, not scipy's (x, y, z, w).";

}  // namespace

PYBIND11_MODULE(quatbezier, m) {
    m.doc() = std::string(
                  "Quaternion curves through rotation keys: piecewise slerp, Shoemake's "
                  "spherical Bezier (Double/Bisect control points, de Casteljau with slerp) "
                  "and squad, with their exact angular velocity.\n\n") +
              kOrderNote +
              "\nTimes are frames; angular velocity is radians per frame in the body frame "
              "(dq/dt = 1/2 q * (0, w)). Keys are normalised and made continuous first; "
              "outside the keys the curve holds the end value.";
    m.attr("__version__") = QUATBEZIER_VERSION;

    py::class_<qb::Curve>(m, "Curve",
                          "A curve built once from its keys and evaluated many times.")
        .def(py::init(&make_curve), py::arg("key_times"), py::arg("key_quats"),
             py::arg("interpolation") = "bezier", py::kw_only(), py::arg("segments") = py::none(),
             py::arg("velocity_left") = py::none(), py::arg("velocity_right") = py::none(),
             py::arg("ends") = "natural",
             "key_times: (N,) strictly increasing frames; key_quats: (N, 4) rows (w, x, y, z); "
             "interpolation: 'slerp', 'bezier' (default) or 'squad'.\n\n"
             "segments: N - 1 kinds, names or codes ('constant' 0: hold the first key, jump at the "
             "next; 'slerp' 1; 'bezier' 2; 'squad' 3), default: every segment of `interpolation`. "
             "velocity_left / velocity_right: (N, 3) body-frame angular velocity (radians per frame) "
             "arriving at / leaving each key, a row with NaN for the rule; Bezier and squad segments "
             "take them. ends: 'natural' (default: a run's missing neighbour mirrored, MATH.md) or "
             "'ease' (at rest) at each run end -- the first and last key and keys next to a constant "
             "segment.")
        .def("evaluate", &evaluate_curve, py::arg("times"),
             "Orientation at each time: array of shape times.shape + (4,), rows (w, x, y, z), "
             "unit norm, continuous along sorted times.")
        .def("angular_velocity", &velocity_curve, py::arg("times"),
             "Body-frame angular velocity (radians per frame) at each time: shape "
             "times.shape + (3,). At a key, the velocity of the segment starting there.")
        .def("evaluate_with_velocity", &value_and_velocity_curve, py::arg("times"),
             "(evaluate(times), angular_velocity(times)) in one pass: the orientations "
             "equal evaluate()'s within a few ulps, the velocities are angular_velocity()'s.")
        .def("midgap_errors", &midgap_errors, py::arg("frames"), py::arg("values"), py::arg("slopes_left"),
             py::arg("slopes_right"), py::arg("kind") = "quaternion", py::arg("order") = "XYZ",
             "EVERY_STEP's measurement: for each gap between consecutive keys (frames (M,); values, "
             "slopes_left, slopes_right (M, C) in the channels of `kind`, as for fewest_keys), the "
             "rotation angle in radians between Blender's per-channel Hermite at the middle of the "
             "gap and this curve there. Returns (M - 1,) float64.")
        .def("fewest_keys", &fewest_keys, py::arg("frames"), py::arg("values"), py::arg("slopes_left"),
             py::arg("slopes_right"), py::arg("forced"), py::arg("tolerance"), py::arg("kind") = "quaternion",
             py::arg("order") = "XYZ", py::arg("spacing") = 0.05,
             "Key reduction: the fewest of the candidate keys (frames (M,); values, slopes_left, "
             "slopes_right (M, C) in the channels of `kind` -- 'quaternion' (w, x, y, z), 'euler' "
             "(x, y, z radians, `order`) or 'axis_angle' (angle, x, y, z); slopes per frame just "
             "before and after each key) such that Blender's per-channel Hermite between kept keys "
             "stays within `tolerance` radians of this curve at every candidate frame and at samples "
             "at most `spacing` frames apart between them. Keeps every `forced` key and both ends. "
             "Returns (kept indices (K,) int64, largest error in radians).")
        .def_property_readonly("key_times",
                               [](const qb::Curve& c) {
                                   return Array(static_cast<py::ssize_t>(c.size()), c.key_times().data());
                               })
        .def_property_readonly(
            "key_quats", [](const qb::Curve& c) { return rows_copy(c.keys()); },
            "The keys as used: normalised and made continuous, rows (w, x, y, z).")
        .def_property_readonly("interpolation",
                               [](const qb::Curve& c) { return qb::interpolation_name(c.interpolation()); })
        .def_property_readonly("ends", [](const qb::Curve& c) { return qb::ends_name(c.ends()); })
        .def_property_readonly(
            "segments",
            [](const qb::Curve& c) {
                const std::vector<qb::SegmentKind> kinds = c.segment_kinds();
                py::array_t<std::uint8_t> out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(kinds.size())});
                for (std::size_t k = 0; k < kinds.size(); ++k) out.mutable_data()[k] = static_cast<std::uint8_t>(kinds[k]);
                return out;
            },
            "The kind of each segment as codes (0 constant, 1 slerp, 2 bezier, 3 squad).")
        .def("__len__", &qb::Curve::size)
        .def("__repr__", [](const qb::Curve& c) {
            std::ostringstream s;
            s << "<quatbezier.Curve " << qb::interpolation_name(c.interpolation()) << ", "
              << c.size() << " keys, frames " << qb::format_number(c.key_times().front())
              << " to " << qb::format_number(c.key_times().back()) << ">";
            return s.str();
        });

    m.def(
        "evaluate",
        [](const py::object& key_times, const py::object& key_quats, const py::object& times,
           const std::string& interpolation) {
            return evaluate_curve(*make_curve(key_times, key_quats, interpolation), times);
        },
        py::arg("key_times"), py::arg("key_quats"), py::arg("times"),
        py::arg("interpolation") = "bezier",
        (std::string("Orientations of the curve through the keys at the given times.\n\n"
                     "key_times (N,) frames, strictly increasing; key_quats (N, 4); times any "
                     "shape; interpolation 'slerp' | 'bezier' | 'squad'. Returns times.shape + (4,).\n") +
         kOrderNote)
            .c_str());

    m.def(
        "angular_velocity",
        [](const py::object& key_times, const py::object& key_quats, const py::object& times,
           const std::string& interpolation) {
            return velocity_curve(*make_curve(key_times, key_quats, interpolation), times);
        },
        py::arg("key_times"), py::arg("key_quats"), py::arg("times"),
        py::arg("interpolation") = "bezier",
        "Exact body-frame angular velocity (radians per frame) of the curve at the given "
        "times: shape times.shape + (3,), with dq/dt = 1/2 q * (0, w).");

    m.def(
        "control_points",
        [](const py::object& key_times, const py::object& key_quats, const std::string& ends_name) {
            const qb::Ends ends = qb::parse_ends(ends_name);
            const Keys k = keys_from(key_times, key_quats);
            Array a(std::vector<py::ssize_t>{static_cast<py::ssize_t>(k.n), 4});
            Array b(std::vector<py::ssize_t>{static_cast<py::ssize_t>(k.n), 4});
            const double* tp = k.times.data();
            const double* qp = k.quats.data();
            double* ap = a.mutable_data();
            double* bp = b.mutable_data();
            {
                py::gil_scoped_release nogil;
                qb::control_points(tp, qp, k.n, ap, bp, ends);
            }
            return py::make_tuple(a, b);
        },
        py::arg("key_times"), py::arg("key_quats"), py::arg("ends") = "natural",
        "Spherical Bezier control points (a, b), each (N, 4): segment n is the cubic "
        "q_n, a_n, b_{n+1}, q_{n+1} (MATH.md), for the keys normalised and made continuous; "
        "ends 'natural' (mirrored neighbour) or 'ease' (a_0 = q_0, b_N = q_N: at rest).");
    m.attr("SEGMENT_KINDS") = py::make_tuple("constant", "slerp", "bezier", "squad");

    m.def(
        "make_continuous",
        [](const py::object& quats) {
            const Array q = quat_rows(quats, "quats");
            const auto n = static_cast<std::size_t>(q.shape(0));
            Array out(std::vector<py::ssize_t>{static_cast<py::ssize_t>(n), 4});
            const double* qp = q.data();
            double* op = out.mutable_data();
            py::gil_scoped_release nogil;
            qb::make_continuous_rows(qp, n, op);
            return out;
        },
        py::arg("quats"),
        "Copy of quats (N, 4) with q[n] negated where dot(q[n-1], q[n]) < 0; q[0] keeps its "
        "sign; not normalised.");

    m.def("fit_keys", &fit_keys, py::arg("frames"), py::arg("values"), py::arg("samples"),
          py::arg("sample_quats"), py::arg("sample_values"), py::arg("forced"), py::arg("tolerance"),
          py::arg("kind") = "quaternion", py::arg("order") = "XYZ",
          "Key reduction with fitted handles: the fewest of the candidate keys (frames (M,), values "
          "(M, C) in the channels of `kind`, as for Curve.fewest_keys) keeping every `forced` one and "
          "both ends, such that between kept keys Blender's per-channel cubic, with both slopes of "
          "each segment fitted to the samples by least squares, stays within `tolerance` radians of "
          "the truth at every sample between them. samples (N,) increasing, holding every candidate "
          "frame; sample_quats (N, 4) the truth (w, x, y, z); sample_values (N, C) the truth in the "
          "candidates' channels and branch. Returns (kept (K,) int64, slopes_left (M, C), "
          "slopes_right (M, C) -- per frame, fitted at the kept keys, 0 elsewhere -- largest error in "
          "radians, the sample frame where it is).");

    m.def("fit_vector_keys", &fit_vector_keys, py::arg("frames"), py::arg("values"), py::arg("samples"),
          py::arg("sample_values"), py::arg("forced"), py::arg("preferred"), py::arg("tolerance"),
          "Location reduction (docs/MATH.md \"Location in the same pass\"): as fit_keys for C plain "
          "channels (values (M, C), sample_values (N, C), a location's x, y, z), the error being the "
          "Euclidean distance to the samples in the channels' units (tolerance too). The fewest keys, "
          "and of those the most on `preferred` candidates (M,) bools. Returns (kept (K,) int64, "
          "slopes_left (M, C), slopes_right (M, C), largest distance, the sample frame where it is).");

    m.def(
        "slerp",
        [](const py::object& q0_obj, const py::object& q1_obj, const py::object& u_obj) {
            const Array q0 = to_array(q0_obj, "q0"), q1 = to_array(q1_obj, "q1");
            for (const auto* a : {&q0, &q1}) {
                if (a->ndim() != 1 || a->shape(0) != 4) {
                    throw qb::InputError(std::string(a == &q0 ? "q0" : "q1") +
                                         " must have shape (4,) as (w, x, y, z), got " +
                                         shape_text(*a));
                }
            }
            const Array u = to_array(u_obj, "u");
            Array out = output_for(u, 4);
            const double* p0 = q0.data();
            const double* p1 = q1.data();
            const double* up = u.data();
            double* op = out.mutable_data();
            const auto m_ = static_cast<std::size_t>(u.size());
            {
                py::gil_scoped_release nogil;
                qb::slerp_rows(p0, p1, up, m_, op);
            }
            return out;
        },
        py::arg("q0"), py::arg("q1"), py::arg("u"),
        "Short-way slerp from q0 to q1 (each (4,), normalised first) at u, a float or an "
        "array: returns u.shape + (4,). u outside [0, 1] extrapolates along the same arc.");
}
