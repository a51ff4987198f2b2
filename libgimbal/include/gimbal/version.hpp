#pragma once
#include <string_view>

#include <gimbal/export.hpp>

namespace gimbal {
// The library's version, "MAJOR.MINOR.PATCH".
GIMBAL_EXPORT std::string_view version() noexcept;
}  // namespace gimbal
