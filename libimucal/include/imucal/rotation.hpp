#pragma once
// Passive elementary rotations of docs/spec/conventions.md: each re-expresses
// a vector in the frame turned by `a` (rad) about the named axis, v_turned = R(a)·v.

#include <Eigen/Core>
#include <cmath>

namespace imucal {

template <class Scalar>
using Mat3 = Eigen::Matrix<Scalar, 3, 3>;
template <class Scalar>
using Vec3 = Eigen::Matrix<Scalar, 3, 1>;

template <class Scalar>
Mat3<Scalar> rot_x(Scalar a) {
  using std::cos, std::sin;
  const Scalar c = cos(a), s = sin(a);
  Mat3<Scalar> r;
  r << Scalar(1), Scalar(0), Scalar(0), Scalar(0), c, s, Scalar(0), -s, c;
  return r;
}

template <class Scalar>
Mat3<Scalar> rot_y(Scalar a) {
  using std::cos, std::sin;
  const Scalar c = cos(a), s = sin(a);
  Mat3<Scalar> r;
  r << c, Scalar(0), -s, Scalar(0), Scalar(1), Scalar(0), s, Scalar(0), c;
  return r;
}

template <class Scalar>
Mat3<Scalar> rot_z(Scalar a) {
  using std::cos, std::sin;
  const Scalar c = cos(a), s = sin(a);
  Mat3<Scalar> r;
  r << c, s, Scalar(0), -s, c, Scalar(0), Scalar(0), Scalar(0), Scalar(1);
  return r;
}

// d/da of rot_y(a).
template <class Scalar>
Mat3<Scalar> rot_y_derivative(Scalar a) {
  using std::cos, std::sin;
  const Scalar c = cos(a), s = sin(a);
  Mat3<Scalar> r;
  r << -s, Scalar(0), -c, Scalar(0), Scalar(0), Scalar(0), c, Scalar(0), -s;
  return r;
}

// The seed's orientation parametrisation: DCM(ϑ) = Rx(ϑx)·Ry(ϑy)·Rz(ϑz).
template <class Scalar>
Mat3<Scalar> dcm_xyz(const Vec3<Scalar>& euler_xyz_rad) {
  return rot_x(euler_xyz_rad.x()) * rot_y(euler_xyz_rad.y()) * rot_z(euler_xyz_rad.z());
}

// Inverse of dcm_xyz for a proper rotation matrix; the middle angle is in [-π/2, π/2].
// With D = Rx(a)Ry(b)Rz(c): D(0,2) = -sin b, D(0,0) = cos b cos c, D(0,1) = cos b sin c,
// D(1,2) = sin a cos b, D(2,2) = cos a cos b.
template <class Scalar>
Vec3<Scalar> euler_xyz_from_dcm(const Mat3<Scalar>& d) {
  using std::asin, std::atan2;
  Scalar s = -d(0, 2);
  if (s > Scalar(1)) s = Scalar(1);
  if (s < Scalar(-1)) s = Scalar(-1);
  return Vec3<Scalar>(atan2(d(1, 2), d(2, 2)), asin(s), atan2(d(0, 1), d(0, 0)));
}

}  // namespace imucal
