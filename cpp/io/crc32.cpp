#include "io/crc32.h"

#include <array>

namespace tc {
namespace {

constexpr std::uint32_t kPolynomial = 0xEDB88320u;

// table[b] = CRC register after shifting the byte b through eight steps.
constexpr std::array<std::uint32_t, 256> make_crc_table() {
  std::array<std::uint32_t, 256> table{};
  for (std::uint32_t byte = 0; byte < 256; ++byte) {
    std::uint32_t reg = byte;
    for (int bit = 0; bit < 8; ++bit) reg = (reg & 1u) ? (reg >> 1) ^ kPolynomial : reg >> 1;
    table[byte] = reg;
  }
  return table;
}

constexpr std::array<std::uint32_t, 256> kCrcTable = make_crc_table();

}  // namespace

std::uint32_t crc32(const void* data, std::size_t size, std::uint32_t crc) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  std::uint32_t reg = crc ^ 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i) reg = kCrcTable[(reg ^ bytes[i]) & 0xFFu] ^ (reg >> 8);
  return reg ^ 0xFFFFFFFFu;
}

}  // namespace tc
