#pragma once
// Mounting of the terminal on the turntable's inner plate.
//
// Conventions (navcal's, stated once):
//  - Body frame b: the terminal's X, Y, Z axes (right-handed).
//  - Navigation frame n: local ENU (x east, y north, z up).
//  - C_b_n rotates body-frame vectors into ENU: v_n = C_b_n · v_b.
//  - "Orientation +x" means body +X points up along the table's vertical (inner)
//    axis. At table azimuth 0 on a level plate the other two body axes lie:
//      +z: X east,  Y north        -z: X east,  Y south
//      +x: Y east,  Z north        -x: Y east,  Z south
//      +y: Z east,  X north        -y: Z east,  X south
//    (every case right-handed; `C_b_plate(orientation)` holds the matrices).
#include <Eigen/Core>
#include <optional>
#include <string_view>

namespace navcal::core {

enum class AxisUp { PlusX, MinusX, PlusY, MinusY, PlusZ, MinusZ };

/// Body axis index 0..2 (x, y, z) that points along the table's vertical.
int vertical_body_axis(AxisUp o);
/// +1 when the named body axis points up, −1 when down.
int vertical_sign(AxisUp o);

/// Rotation from body to the table plate frame (plate frame = ENU when the
/// table azimuth is 0 and the plate is level).
Eigen::Matrix3d C_b_plate(AxisUp o);

/// "+x", "-x", … "-z" ↔ AxisUp. parse returns nullopt for anything else.
std::optional<AxisUp> parse_axis_up(std::string_view s);
std::string_view to_string(AxisUp o);

}  // namespace navcal::core
