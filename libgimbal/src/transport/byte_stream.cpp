#include <gimbal/byte_stream.hpp>

namespace gimbal {

ByteStream::~ByteStream() = default;

}  // namespace gimbal
