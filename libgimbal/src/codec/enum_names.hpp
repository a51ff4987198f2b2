#pragma once
// Name tables behind the codec's to_string()/parse_*() pairs. Private.

#include <array>
#include <cstddef>
#include <optional>
#include <string_view>
#include <utility>

namespace gimbal::detail {

template <class E, std::size_t N>
using EnumNames = std::array<std::pair<E, std::string_view>, N>;

template <class E, std::size_t N>
std::string_view name_of(const EnumNames<E, N>& table, E v) noexcept {
  for (const auto& [e, name] : table)
    if (e == v) return name;
  return "unknown";
}

template <class E, std::size_t N>
std::optional<E> value_of(const EnumNames<E, N>& table, std::string_view s) noexcept {
  for (const auto& [e, name] : table)
    if (name == s) return e;
  return std::nullopt;
}

}  // namespace gimbal::detail
