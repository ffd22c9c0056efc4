#include "quatbezier/channels.hpp"

#include <cctype>
#include <cmath>

#include "quatbezier/errors.hpp"

namespace quatbezier {

ChannelLayout parse_layout(const std::string& kind, const std::string& order) {
    std::string k;
    for (char c : kind) k += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    ChannelLayout out;
    if (k == "quaternion") {
        out.kind = ChannelLayout::Quaternion;
    } else if (k == "axis_angle") {
        out.kind = ChannelLayout::AxisAngle;
    } else if (k == "euler") {
        out.kind = ChannelLayout::Euler;
        bool seen[3] = {false, false, false};
        bool ok = order.size() == 3;
        for (std::size_t i = 0; ok && i < 3; ++i) {
            const int axis = std::toupper(static_cast<unsigned char>(order[i])) - 'X';
            ok = axis >= 0 && axis < 3 && !seen[axis];
            if (ok) {
                seen[axis] = true;
                out.axes[i] = axis;
            }
        }
        if (!ok) {
            throw InputError("unknown Euler order '" + order +
                             "': expected one of XYZ, XZY, YXZ, YZX, ZXY, ZYX");
        }
    } else {
        throw InputError("unknown channel kind '" + kind +
                         "': expected 'quaternion', 'euler' or 'axis_angle'");
    }
    return out;
}

Quat<double> channels_to_quat(const ChannelLayout& layout, const double* v) {
    switch (layout.kind) {
        case ChannelLayout::Quaternion: {
            const Quat<double> q = quat_wxyz(v[0], v[1], v[2], v[3]);
            const double n = norm4(q);
            return n > 0 ? q * (1.0 / n) : identity<double>();
        }
        case ChannelLayout::Euler: {
            // Blender: the first axis of the order is applied first, q = q3 q2 q1.
            Quat<double> q = identity<double>();
            for (int axis : layout.axes) {
                const double h = 0.5 * v[axis];
                double xyz[3] = {0, 0, 0};
                xyz[axis] = std::sin(h);
                q = quat_wxyz(std::cos(h), xyz[0], xyz[1], xyz[2]) * q;
            }
            return q;
        }
        case ChannelLayout::AxisAngle: {
            const double n = std::sqrt(v[1] * v[1] + v[2] * v[2] + v[3] * v[3]);
            if (!(n > 0)) return identity<double>();
            const double h = 0.5 * v[0], s = std::sin(h) / n;
            return quat_wxyz(std::cos(h), s * v[1], s * v[2], s * v[3]);
        }
    }
    return identity<double>();
}

}  // namespace quatbezier
