#include "navcal/core/orientation.hpp"

namespace navcal::core {

int vertical_body_axis(AxisUp o) {
  switch (o) {
    case AxisUp::PlusX: case AxisUp::MinusX: return 0;
    case AxisUp::PlusY: case AxisUp::MinusY: return 1;
    case AxisUp::PlusZ: case AxisUp::MinusZ: return 2;
  }
  return 2;
}

int vertical_sign(AxisUp o) {
  return (o == AxisUp::PlusX || o == AxisUp::PlusY || o == AxisUp::PlusZ) ? 1 : -1;
}

Eigen::Matrix3d C_b_plate(AxisUp o) {
  // Columns are the body axes X, Y, Z expressed in the plate frame (E, N, U at azimuth 0).
  Eigen::Matrix3d C;
  switch (o) {
    case AxisUp::PlusZ: C << 1, 0, 0,  0, 1, 0,  0, 0, 1; break;    // X east, Y north, Z up
    case AxisUp::MinusZ: C << 1, 0, 0,  0, -1, 0,  0, 0, -1; break; // X east, Y south, Z down
    case AxisUp::PlusX: C << 0, 1, 0,  0, 0, 1,  1, 0, 0; break;    // X up, Y east, Z north
    case AxisUp::MinusX: C << 0, 1, 0,  0, 0, -1,  -1, 0, 0; break; // X down, Y east, Z south
    case AxisUp::PlusY: C << 0, 0, 1,  1, 0, 0,  0, 1, 0; break;    // Y up, Z east, X north
    case AxisUp::MinusY: C << 0, 0, 1,  -1, 0, 0,  0, -1, 0; break; // Y down, Z east, X south
  }
  return C;
}

std::optional<AxisUp> parse_axis_up(std::string_view s) {
  if (s == "+x") return AxisUp::PlusX;
  if (s == "-x") return AxisUp::MinusX;
  if (s == "+y") return AxisUp::PlusY;
  if (s == "-y") return AxisUp::MinusY;
  if (s == "+z") return AxisUp::PlusZ;
  if (s == "-z") return AxisUp::MinusZ;
  return std::nullopt;
}

std::string_view to_string(AxisUp o) {
  switch (o) {
    case AxisUp::PlusX: return "+x";
    case AxisUp::MinusX: return "-x";
    case AxisUp::PlusY: return "+y";
    case AxisUp::MinusY: return "-y";
    case AxisUp::PlusZ: return "+z";
    case AxisUp::MinusZ: return "-z";
  }
  return "?";
}

}  // namespace navcal::core
