// Bounds-checked little-endian reading of model files, and the CRC32 that guards them.
// Every model loader goes through this so a truncated or corrupt file is an error, never a crash.
#pragma once
#include <cstdint>
#include <cstring>
#include <string>

namespace aumotion {

// CRC-32 (IEEE 802.3, reflected, as zlib.crc32) over `size` bytes.
uint32_t crc32(const uint8_t* data, size_t size);

class ByteReader {
 public:
  ByteReader(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  bool ok() const { return ok_; }
  size_t remaining() const { return ok_ ? size_ - pos_ : 0; }
  size_t position() const { return pos_; }

  // Copies `n` bytes; on overrun marks the reader failed and zero-fills, so callers can check once.
  bool read(void* dst, size_t n) {
    if (!ok_ || n > size_ - pos_) {
      ok_ = false;
      std::memset(dst, 0, n);
      return false;
    }
    std::memcpy(dst, data_ + pos_, n);
    pos_ += n;
    return true;
  }
  uint32_t u32() { uint32_t v; read(&v, 4); return v; }
  float f32() { float v; read(&v, 4); return v; }
  const uint8_t* skip(size_t n) {
    if (!ok_ || n > size_ - pos_) { ok_ = false; return nullptr; }
    const uint8_t* p = data_ + pos_;
    pos_ += n;
    return p;
  }

 private:
  const uint8_t* data_;
  size_t size_;
  size_t pos_ = 0;
  bool ok_ = true;
};

// Checks magic, version and the trailing CRC32 of a model file laid out as
// [magic(4) | version u32 | payload ... | crc32 u32 of everything before it].
bool checkModelEnvelope(const uint8_t* bytes, size_t size, const char magic[4], uint32_t version,
                        const char* what, std::string* error);

}  // namespace aumotion
