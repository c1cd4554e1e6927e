#include "navcal/drivers/formats/gsim_imu_frame.hpp"

#include <bit>
#include <cmath>
#include <cstring>

#include "navcal/drivers/formats/novatel.hpp"

namespace navcal::drivers::formats {

namespace {

void put_u32(std::string& out, std::uint32_t v) {
  for (int b = 0; b < 4; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xFFu));
}
void put_u64(std::string& out, std::uint64_t v) {
  for (int b = 0; b < 8; ++b) out.push_back(static_cast<char>((v >> (8 * b)) & 0xFFu));
}
void put_f64(std::string& out, double v) { put_u64(out, std::bit_cast<std::uint64_t>(v)); }

std::uint32_t get_u32(const char* p) {
  std::uint32_t v = 0;
  for (int b = 3; b >= 0; --b) v = (v << 8) | static_cast<std::uint8_t>(p[b]);
  return v;
}
std::uint64_t get_u64(const char* p) {
  std::uint64_t v = 0;
  for (int b = 7; b >= 0; --b) v = (v << 8) | static_cast<std::uint8_t>(p[b]);
  return v;
}
double get_f64(const char* p) { return std::bit_cast<double>(get_u64(p)); }

bool sync_at(const std::string& b, std::size_t i) {
  return static_cast<std::uint8_t>(b[i]) == kGsimImuSync[0] && static_cast<std::uint8_t>(b[i + 1]) == kGsimImuSync[1] &&
         static_cast<std::uint8_t>(b[i + 2]) == kGsimImuSync[2];
}

}  // namespace

std::string encode_gsim_imu_frame(const core::ImuIncrement& inc, std::uint32_t sequence) {
  std::string out;
  out.reserve(kGsimImuFrameSize);
  for (std::uint8_t s : kGsimImuSync) out.push_back(static_cast<char>(s));
  out.push_back(static_cast<char>(kGsimImuPayloadLength));
  put_u64(out, static_cast<std::uint64_t>(inc.t));
  put_f64(out, inc.dt_s);
  for (int i = 0; i < 3; ++i) put_f64(out, inc.dtheta_rad[i]);
  for (int i = 0; i < 3; ++i) put_f64(out, inc.dv_mps[i]);
  put_u32(out, sequence);
  put_u32(out, crc32_novatel(out));
  return out;
}

GsimImuFrameDecoder::Step GsimImuFrameDecoder::step(std::size_t& i, Frame& out) {
  const std::size_t n = buf_.size();
  // Find the next sync pattern; bytes before it are garbage. Keep up to two
  // trailing bytes that may be the start of a sync split across pushes.
  std::size_t j = i;
  while (j + 3 <= n && !sync_at(buf_, j)) ++j;
  if (j + 3 > n) {
    // No complete sync in [i, n): the last bytes may begin one.
    std::size_t keep = 0;
    if (n - i >= 1 && static_cast<std::uint8_t>(buf_[n - 1]) == kGsimImuSync[0]) keep = 1;
    if (n - i >= 2 && static_cast<std::uint8_t>(buf_[n - 2]) == kGsimImuSync[0] &&
        static_cast<std::uint8_t>(buf_[n - 1]) == kGsimImuSync[1])
      keep = 2;
    garbage_ += (n - i) - keep;
    i = n - keep;
    return Step::NeedMore;
  }
  garbage_ += j - i;
  i = j;
  if (n - i < 4) return Step::NeedMore;
  if (static_cast<std::uint8_t>(buf_[i + 3]) != kGsimImuPayloadLength) {
    ++invalid_;
    garbage_ += 1;
    i += 1;  // resync from the next byte
    return Step::Skipped;
  }
  if (n - i < kGsimImuFrameSize) return Step::NeedMore;
  const char* p = buf_.data() + i;
  const std::uint32_t crc = get_u32(p + 72);
  if (crc != crc32_novatel(std::string_view(p, 72))) {
    ++crc_errors_;
    garbage_ += 1;
    i += 1;
    return Step::Skipped;
  }
  core::ImuIncrement inc;
  inc.t = static_cast<core::GpsTimeNs>(get_u64(p + 4));
  inc.dt_s = get_f64(p + 12);
  for (int k = 0; k < 3; ++k) {
    inc.dtheta_rad[k] = get_f64(p + 20 + 8 * k);
    inc.dv_mps[k] = get_f64(p + 44 + 8 * k);
  }
  const std::uint32_t seq = get_u32(p + 68);
  if (!(inc.t >= 0 && inc.dt_s > 0.0 && inc.dt_s <= 1.0 && inc.dtheta_rad.allFinite() && inc.dv_mps.allFinite())) {
    ++invalid_;
    i += kGsimImuFrameSize;  // a well-formed frame with impossible contents: skip it whole
    return Step::Skipped;
  }
  i += kGsimImuFrameSize;
  if (have_sequence_) {
    const std::uint32_t missing = seq - last_sequence_ - 1u;
    if (missing < 0x80000000u) gaps_ += missing;  // a step backwards is a restart of the sender, not a gap
  }
  have_sequence_ = true;
  last_sequence_ = seq;
  ++frames_;
  out.increment = inc;
  out.sequence = seq;
  return Step::Good;
}

}  // namespace navcal::drivers::formats
