// Mounting of the terminal on the inner plate (orientation.hpp).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <array>
#include <string>

#include "navcal/core/orientation.hpp"

namespace navcal::core {
namespace {

constexpr std::array<AxisUp, 6> kAll{AxisUp::PlusX, AxisUp::MinusX, AxisUp::PlusY,
                                     AxisUp::MinusY, AxisUp::PlusZ, AxisUp::MinusZ};

// Guards: every mounting matrix is a proper rotation (orthonormal, det +1); a
// reflection would flip the sign of one measured rate.
TEST(Orientation, ProperRotationForAllSix) {
  for (AxisUp o : kAll) {
    const Eigen::Matrix3d C = C_b_plate(o);
    EXPECT_TRUE((C.transpose() * C).isApprox(Eigen::Matrix3d::Identity(), 1e-15)) << to_string(o);
    EXPECT_NEAR(C.determinant(), 1.0, 1e-15) << to_string(o);
  }
}

// Guards: the named body axis maps onto plate up (+U) or down, consistent with
// vertical_body_axis / vertical_sign, and no other body axis has a vertical part.
TEST(Orientation, VerticalAxisAndSign) {
  const std::array<std::pair<int, int>, 6> expected{{{0, 1}, {0, -1}, {1, 1}, {1, -1}, {2, 1}, {2, -1}}};
  for (std::size_t k = 0; k < kAll.size(); ++k) {
    const AxisUp o = kAll[k];
    EXPECT_EQ(vertical_body_axis(o), expected[k].first) << to_string(o);
    EXPECT_EQ(vertical_sign(o), expected[k].second) << to_string(o);
    const Eigen::Matrix3d C = C_b_plate(o);
    const int axis = vertical_body_axis(o);
    for (int j = 0; j < 3; ++j) EXPECT_EQ(C(2, j), j == axis ? vertical_sign(o) : 0) << to_string(o) << " col " << j;
    // A rotation about the table's vertical at rate w is seen by the body as w·C_plate_b·e_U.
    const Eigen::Vector3d omega_b = C.transpose() * Eigen::Vector3d(0, 0, 1);
    EXPECT_EQ(omega_b[axis], vertical_sign(o));
  }
}

// Guards: the horizontal axes follow the table in the header (columns = body axes in ENU).
TEST(Orientation, HorizontalAxesMatchHeaderTable) {
  const Eigen::Vector3d E(1, 0, 0), N(0, 1, 0), U(0, 0, 1);
  auto col = [](AxisUp o, int j) { return Eigen::Vector3d(C_b_plate(o).col(j)); };
  // +z: X east, Y north;  -z: X east, Y south
  EXPECT_EQ(col(AxisUp::PlusZ, 0), E);
  EXPECT_EQ(col(AxisUp::PlusZ, 1), N);
  EXPECT_EQ(col(AxisUp::MinusZ, 0), E);
  EXPECT_EQ(col(AxisUp::MinusZ, 1), Eigen::Vector3d(-N));
  // +x: Y east, Z north;  -x: Y east, Z south
  EXPECT_EQ(col(AxisUp::PlusX, 1), E);
  EXPECT_EQ(col(AxisUp::PlusX, 2), N);
  EXPECT_EQ(col(AxisUp::MinusX, 1), E);
  EXPECT_EQ(col(AxisUp::MinusX, 2), Eigen::Vector3d(-N));
  // +y: Z east, X north;  -y: Z east, X south
  EXPECT_EQ(col(AxisUp::PlusY, 2), E);
  EXPECT_EQ(col(AxisUp::PlusY, 0), N);
  EXPECT_EQ(col(AxisUp::MinusY, 2), E);
  EXPECT_EQ(col(AxisUp::MinusY, 0), Eigen::Vector3d(-N));
  EXPECT_EQ(col(AxisUp::PlusX, 0), U);
  EXPECT_EQ(col(AxisUp::MinusY, 1), Eigen::Vector3d(-U));
}

// Guards: the text form used in job files and the API round-trips, and
// near-misses are rejected instead of guessed.
TEST(Orientation, ParseToStringRoundTrip) {
  for (AxisUp o : kAll) {
    const auto parsed = parse_axis_up(to_string(o));
    ASSERT_TRUE(parsed.has_value()) << to_string(o);
    EXPECT_EQ(*parsed, o);
  }
  EXPECT_EQ(to_string(AxisUp::PlusX), "+x");
  EXPECT_EQ(to_string(AxisUp::MinusZ), "-z");
  for (const std::string bad : {"", "x", "+X", " +x", "+x ", "+w", "--x", "+xy"})
    EXPECT_FALSE(parse_axis_up(bad).has_value()) << "'" << bad << "'";
}

}  // namespace
}  // namespace navcal::core
