// The GSIM/1 binary IMU frame: exact round trip, resync over garbage and
// corrupted frames whatever the chunking, counters.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "navcal/drivers/formats/gsim_imu_frame.hpp"

using namespace navcal;
using namespace navcal::drivers::formats;

namespace {

core::ImuIncrement make_increment(int k) {
  core::ImuIncrement inc;
  inc.t = 1'400'000'000'000'000'000LL + k * 5'000'000LL;
  inc.dt_s = 0.005;
  inc.dtheta_rad = Eigen::Vector3d(1e-6 * k, -3.25e-4, 0.1 / 3.0);
  inc.dv_mps = Eigen::Vector3d(0.049, -1e-9 * k, 9.80665 * 0.005);
  return inc;
}

struct Decoded {
  std::vector<GsimImuFrameDecoder::Frame> frames;
  std::uint64_t crc = 0, invalid = 0, garbage = 0, gaps = 0;
};

Decoded decode(const std::string& bytes, std::size_t chunk) {
  GsimImuFrameDecoder d;
  Decoded out;
  for (std::size_t i = 0; i < bytes.size(); i += chunk)
    d.push(std::string_view(bytes).substr(i, chunk), [&](const GsimImuFrameDecoder::Frame& f) { out.frames.push_back(f); });
  out.crc = d.crc_errors();
  out.invalid = d.invalid();
  out.garbage = d.garbage_bytes();
  out.gaps = d.sequence_gaps();
  return out;
}

}  // namespace

TEST(GsimImuFrame, RoundTripsBitExactly) {
  const core::ImuIncrement inc = make_increment(7);
  const std::string f = encode_gsim_imu_frame(inc, 42);
  ASSERT_EQ(f.size(), kGsimImuFrameSize);
  EXPECT_EQ(static_cast<unsigned char>(f[0]), 0xAA);
  EXPECT_EQ(static_cast<unsigned char>(f[3]), kGsimImuPayloadLength);
  const Decoded d = decode(f, f.size());
  ASSERT_EQ(d.frames.size(), 1u);
  EXPECT_EQ(d.frames[0].sequence, 42u);
  EXPECT_EQ(d.frames[0].increment.t, inc.t);
  EXPECT_EQ(d.frames[0].increment.dt_s, inc.dt_s);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(d.frames[0].increment.dtheta_rad[i], inc.dtheta_rad[i]);
    EXPECT_EQ(d.frames[0].increment.dv_mps[i], inc.dv_mps[i]);
  }
  EXPECT_EQ(d.crc + d.invalid + d.garbage, 0u);
}

TEST(GsimImuFrame, ResyncsOverGarbageAndCorruptionWhateverTheChunking) {
  std::string stream = "\x01\x02junk\xAA\x44";  // garbage ending in a partial sync
  std::vector<int> good;
  for (int k = 0; k < 20; ++k) {
    std::string f = encode_gsim_imu_frame(make_increment(k), static_cast<std::uint32_t>(k));
    if (k == 5) f[30] = static_cast<char>(f[30] ^ 0x10);  // CRC fails
    else if (k == 9) f[3] = 12;                          // wrong length byte
    else if (k == 13) stream += "\xAA\x44\x49";          // a false sync right before a frame
    else if (k == 17) stream += std::string("\xAA\x44\x49\x44", 4) + "short";  // a false header, then a real frame
    if (k != 5 && k != 9) good.push_back(k);
    stream += f;
    if (k % 4 == 0) stream += "$GTIMU,not,binary*00\r\n";
  }
  const Decoded whole = decode(stream, stream.size());
  ASSERT_EQ(whole.frames.size(), good.size());
  for (std::size_t i = 0; i < good.size(); ++i) EXPECT_EQ(whole.frames[i].sequence, static_cast<std::uint32_t>(good[i]));
  EXPECT_GE(whole.crc, 1u);      // frame 5, and the false header before frame 17
  EXPECT_GE(whole.invalid, 1u);  // frame 9's length byte
  EXPECT_GT(whole.garbage, 0u);
  EXPECT_EQ(whole.gaps, 2u);     // sequences 5 and 9 missing
  for (std::size_t chunk : {1u, 2u, 3u, 7u, 75u, 76u, 77u, 500u}) {
    const Decoded split = decode(stream, chunk);
    ASSERT_EQ(split.frames.size(), whole.frames.size()) << "chunk " << chunk;
    for (std::size_t i = 0; i < split.frames.size(); ++i) EXPECT_EQ(split.frames[i].sequence, whole.frames[i].sequence);
    EXPECT_EQ(split.crc, whole.crc) << "chunk " << chunk;
    EXPECT_EQ(split.invalid, whole.invalid) << "chunk " << chunk;
    EXPECT_EQ(split.garbage, whole.garbage) << "chunk " << chunk;
  }
}

TEST(GsimImuFrame, AGoodCrcOverImpossibleContentsIsRefused) {
  core::ImuIncrement bad = make_increment(1);
  bad.dt_s = 0.0;
  core::ImuIncrement nan = make_increment(2);
  nan.dv_mps[1] = std::numeric_limits<double>::quiet_NaN();
  const std::string stream = encode_gsim_imu_frame(bad, 1) + encode_gsim_imu_frame(nan, 2) + encode_gsim_imu_frame(make_increment(3), 3);
  const Decoded d = decode(stream, 10);
  ASSERT_EQ(d.frames.size(), 1u);
  EXPECT_EQ(d.frames[0].sequence, 3u);
  EXPECT_EQ(d.invalid, 2u);
  EXPECT_EQ(d.crc, 0u);
}
