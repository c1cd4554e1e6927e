// GsimImuFrameDecoder (the GSIM/1 binary IMU frame).
// Input: one selector byte (chunk size), then the byte stream.
// Invariants: decoding does not depend on how the stream is split into push()
// calls (frames, every counter); every frame passed out is sane (time tag ≥ 0,
// 0 < dt ≤ 1 s, finite increments) and re-encodes to a frame that decodes to
// the same values; the counted bytes never exceed the input; a clean frame
// appended after the input (past any partial frame) is always found.
#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <vector>

#include "fuzz_common.hpp"
#include "navcal/drivers/formats/gsim_imu_frame.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {

struct Decoded {
  std::vector<GsimImuFrameDecoder::Frame> frames;
  std::uint64_t crc = 0, invalid = 0, garbage = 0, gaps = 0;
};

Decoded decode(std::string_view bytes, std::size_t chunk) {
  GsimImuFrameDecoder d;
  Decoded out;
  const auto on_frame = [&](const GsimImuFrameDecoder::Frame& f) { out.frames.push_back(f); };
  if (chunk == 0) {
    d.push(bytes, on_frame);
  } else {
    for (std::size_t i = 0; i < bytes.size(); i += chunk) d.push(bytes.substr(i, chunk), on_frame);
  }
  out.crc = d.crc_errors();
  out.invalid = d.invalid();
  out.garbage = d.garbage_bytes();
  out.gaps = d.sequence_gaps();
  FUZZ_CHECK(d.frames() == out.frames.size());
  FUZZ_CHECK(d.pending_bytes() <= bytes.size());
  return out;
}

bool same(const core::ImuIncrement& a, const core::ImuIncrement& b) {
  return a.t == b.t && std::memcmp(&a.dt_s, &b.dt_s, sizeof(double)) == 0 && a.dtheta_rad == b.dtheta_rad && a.dv_mps == b.dv_mps;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::string_view in(reinterpret_cast<const char*>(data), size);
  const std::uint8_t sel = fuzz::take_byte(in);
  const std::size_t chunk = 1 + (sel & 0x7F);  // 1…128 bytes per push

  const Decoded whole = decode(in, 0);
  const Decoded split = decode(in, chunk);
  FUZZ_CHECK(whole.frames.size() == split.frames.size());
  for (std::size_t i = 0; i < whole.frames.size(); ++i) {
    FUZZ_CHECK(same(whole.frames[i].increment, split.frames[i].increment));
    FUZZ_CHECK(whole.frames[i].sequence == split.frames[i].sequence);
  }
  FUZZ_CHECK(whole.crc == split.crc && whole.invalid == split.invalid && whole.garbage == split.garbage && whole.gaps == split.gaps);
  FUZZ_CHECK(whole.garbage <= in.size());
  FUZZ_CHECK(whole.frames.size() * kGsimImuFrameSize <= in.size());

  for (const auto& f : whole.frames) {
    const core::ImuIncrement& inc = f.increment;
    FUZZ_CHECK(inc.t >= 0);
    FUZZ_CHECK(inc.dt_s > 0.0 && inc.dt_s <= 1.0);
    FUZZ_CHECK(inc.dtheta_rad.allFinite() && inc.dv_mps.allFinite());
    const Decoded again = decode(encode_gsim_imu_frame(inc, f.sequence), 0);
    FUZZ_CHECK(again.frames.size() == 1 && same(again.frames[0].increment, inc));
  }

  // A clean frame after the input, preceded by enough filler to complete any
  // partial frame the input left pending, is always decoded.
  core::ImuIncrement good;
  good.t = 1;
  good.dt_s = 0.005;
  std::string tail(in);
  tail.append(kGsimImuFrameSize, '\0');
  tail += encode_gsim_imu_frame(good, 0);
  const Decoded with_tail = decode(tail, chunk);
  FUZZ_CHECK(!with_tail.frames.empty() && same(with_tail.frames.back().increment, good));
  return 0;
}
