#pragma once
// Eigen → nlohmann JSON values for the methods' extra calibration fields.

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace imucal::detail {

template <class Derived>
nlohmann::ordered_json vector_json(const Eigen::MatrixBase<Derived>& v) {
  nlohmann::ordered_json j = nlohmann::ordered_json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) j.push_back(v(i));
  return j;
}

template <class Derived>
nlohmann::ordered_json matrix_json(const Eigen::MatrixBase<Derived>& m) {
  nlohmann::ordered_json j = nlohmann::ordered_json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) j.push_back(vector_json(m.row(r)));
  return j;
}

}  // namespace imucal::detail
