// CRC-32 as computed by zlib's crc32() (reflected polynomial 0xEDB88320,
// initial value and final xor 0xFFFFFFFF).
#pragma once

#include <cstddef>
#include <cstdint>

namespace tc {

/// CRC of `size` bytes at `data`. Pass a previous result as `crc` to continue
/// a running checksum over several buffers (crc32(b, crc32(a)) == crc32(a+b)).
std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t crc = 0);

}  // namespace tc
