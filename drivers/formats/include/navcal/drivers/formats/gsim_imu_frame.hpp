#pragma once
// The GSIM/1 simulator's binary IMU frame (the "binary" IMU_CONFIG format), and
// a resyncing streaming decoder. No sockets here: bytes in, increments out.
//
// Frame, 76 bytes, every multi-byte field little-endian:
//   offset  size  field
//        0     3  sync 0xAA 0x44 0x49 (distinct from NovAtel's binary 0xAA 0x44 0x12)
//        3     1  payload length = 68 (bytes 4…71)
//        4     8  int64   time tag, ns since the GPS epoch (end of the interval)
//       12     8  float64 interval length dt [s]
//       20    24  float64 Δθ x, y, z [rad] (sensor axes)
//       44    24  float64 Δv x, y, z [m/s]
//       68     4  uint32  sequence number (wraps)
//       72     4  uint32  CRC-32 of bytes 0…71, NovAtel's (formats::crc32_novatel:
//                         polynomial 0xEDB88320 reflected, init 0, no final XOR)
// float64 keeps the increments exactly: the frame carries what the simulator's
// synthesiser produced, with no quantisation. At 460800 baud (46 080 bytes/s
// with 8N1 framing: 10 bits a byte) a line carries 606 frames/s.
#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "navcal/core/imu_synthesis.hpp"

namespace navcal::drivers::formats {

inline constexpr std::size_t kGsimImuFrameSize = 76;
inline constexpr std::uint8_t kGsimImuSync[3] = {0xAA, 0x44, 0x49};
inline constexpr std::uint8_t kGsimImuPayloadLength = 68;  ///< bytes 4…71 (time, dt, Δθ, Δv, sequence)

/// One frame (exactly kGsimImuFrameSize bytes).
std::string encode_gsim_imu_frame(const core::ImuIncrement& inc, std::uint32_t sequence);

/// Streaming decoder: push any chunking of a byte stream; frames with a good CRC
/// and sane contents (time tag ≥ 0, 0 < dt ≤ 1 s, finite increments) are passed
/// to the callback. Anything else is skipped byte by byte until the next sync
/// pattern (resync) and counted: bytes outside frames as garbage, frames whose
/// CRC fails as crc_errors, frames with a good CRC but impossible contents (or
/// a wrong length byte) as invalid. Lost frames show as gaps in the sequence
/// (sequence_gaps counts the frames missing between consecutive good ones).
class GsimImuFrameDecoder {
 public:
  struct Frame {
    core::ImuIncrement increment;
    std::uint32_t sequence = 0;
  };
  template <class OnFrame>
  void push(std::string_view bytes, OnFrame&& on_frame) {
    buf_.append(bytes.data(), bytes.size());
    std::size_t i = 0;
    Frame f;
    for (;;) {
      const Step s = step(i, f);
      if (s == Step::NeedMore) break;
      if (s == Step::Good) on_frame(static_cast<const Frame&>(f));
    }
    buf_.erase(0, i);
  }
  std::uint64_t frames() const { return frames_; }
  std::uint64_t crc_errors() const { return crc_errors_; }
  std::uint64_t invalid() const { return invalid_; }
  std::uint64_t garbage_bytes() const { return garbage_; }
  std::uint64_t sequence_gaps() const { return gaps_; }
  /// Bytes held waiting for the rest of a frame.
  std::size_t pending_bytes() const { return buf_.size(); }

 private:
  enum class Step { NeedMore, Good, Skipped };
  Step step(std::size_t& i, Frame& out);
  std::string buf_;
  bool have_sequence_ = false;
  std::uint32_t last_sequence_ = 0;
  std::uint64_t frames_ = 0, crc_errors_ = 0, invalid_ = 0, garbage_ = 0, gaps_ = 0;
};

}  // namespace navcal::drivers::formats
