#include <gimbal/version.hpp>

namespace gimbal {
std::string_view version() noexcept { return GIMBALCAL_VERSION_STRING; }
}  // namespace gimbal
