#include "byte_reader.hpp"

namespace aumotion {

namespace {
struct Crc32Table {
  uint32_t t[256];
  Crc32Table() {
    for (uint32_t i = 0; i < 256; ++i) {
      uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
  }
};
}  // namespace

uint32_t crc32(const uint8_t* data, size_t size) {
  static const Crc32Table table;
  uint32_t c = 0xFFFFFFFFu;
  for (size_t i = 0; i < size; ++i) c = table.t[(c ^ data[i]) & 0xFF] ^ (c >> 8);
  return c ^ 0xFFFFFFFFu;
}

bool checkModelEnvelope(const uint8_t* bytes, size_t size, const char magic[4], uint32_t version,
                        const char* what, std::string* error) {
  auto fail = [&](const std::string& msg) {
    if (error) *error = std::string(what) + ": " + msg;
    return false;
  };
  if (bytes == nullptr || size < 12) return fail("file is empty or truncated (" + std::to_string(size) + " bytes)");
  if (std::memcmp(bytes, magic, 4) != 0) return fail("not a " + std::string(magic, 4) + " model file (bad magic)");
  uint32_t fileVersion;
  std::memcpy(&fileVersion, bytes + 4, 4);
  if (fileVersion != version)
    return fail("unsupported version " + std::to_string(fileVersion) + " (expected " + std::to_string(version) + ")");
  uint32_t stored;
  std::memcpy(&stored, bytes + size - 4, 4);
  if (crc32(bytes, size - 4) != stored) return fail("checksum mismatch: the file is truncated or corrupt");
  return true;
}

}  // namespace aumotion
