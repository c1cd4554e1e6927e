// The navigation path of every terminal link: $GPFPD and NovAtel #INSPVAXA
// lines into next_nav(), beside $GTIMU into next_imu(), over the TCP client,
// TCP server, serial and file replay links. The terminal is played with plain
// POSIX calls (a listening socket, a client socket, a pseudo-terminal, a file).
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "navcal/core/nav_epoch.hpp"
#include "navcal/core/time.hpp"
#include "navcal/core/units.hpp"
#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/file_replay_terminal_link.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/formats/nmea0183.hpp"
#include "navcal/drivers/formats/novatel.hpp"
#include "navcal/drivers/serial_terminal_link.hpp"
#include "navcal/drivers/tcp_server_terminal_link.hpp"
#include "navcal/drivers/tcp_terminal_link.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using core::NavSolution;
using drivers::DeviceError;
using drivers::TerminalLink;
namespace formats = drivers::formats;

namespace {

constexpr int kWeek = 2300;

// Epoch / sample i: 10 Hz from TOW 1000 s.
std::int64_t tow_ms(int i) { return 1'000'000 + 100 * static_cast<std::int64_t>(i); }
core::GpsTimeNs time_of(int i) {
  return static_cast<core::GpsTimeNs>(kWeek) * core::kSecondsPerWeek * core::kNsPerSecond + tow_ms(i) * 1'000'000;
}

// What epoch i must become. Values exactly representable in both formats'
// decimals, so they compare to 1e-9.
struct NavTruth {
  double lat_deg, lon_deg, height_m, ve, vn, vu, heading_deg, pitch_deg, roll_deg;
  NavSolution solution;
};

bool is_gpfpd(int i) { return i % 2 == 0; }

NavTruth truth(int i) {
  NavTruth t{};
  t.lat_deg = 30.0 + 1e-5 * i;
  t.lon_deg = 114.25 - 2e-5 * i;
  t.height_m = 50.0 + 0.25 * i;
  t.ve = 1.5;
  t.vn = -2.25 + 0.125 * (i % 8);
  t.vu = 0.125;
  t.heading_deg = 10.0 + i % 300;
  t.pitch_deg = 1.5;
  t.roll_deg = -2.5;
  static constexpr NavSolution kGpfpd[] = {NavSolution::RtkFixed, NavSolution::Single, NavSolution::InertialOnly, NavSolution::None};
  static constexpr NavSolution kInspvax[] = {NavSolution::RtkFixed, NavSolution::Single, NavSolution::RtkFloat, NavSolution::None};
  t.solution = is_gpfpd(i) ? kGpfpd[(i / 2) % 4] : kInspvax[(i / 2) % 4];
  return t;
}

// $GPFPD for epoch i, with the status byte that maps to truth(i).solution
// (0x13: BDS in the high nibble, GNSS position in the low one).
std::string gpfpd_line(int i, std::uint8_t status_override = 0xFF) {
  const NavTruth t = truth(i);
  core::NavEpoch e;
  e.t = time_of(i);
  e.lat_rad = core::deg_to_rad(t.lat_deg);
  e.lon_rad = core::deg_to_rad(t.lon_deg);
  e.height_m = t.height_m;
  e.v_enu_mps = {t.ve, t.vn, t.vu};
  e.heading_rad = core::deg_to_rad(t.heading_deg);
  e.pitch_rad = core::deg_to_rad(t.pitch_deg);
  e.roll_rad = core::deg_to_rad(t.roll_deg);
  e.satellites = 12;
  static constexpr std::uint8_t kStatus[] = {0x05, 0x13, 0x02, 0x00};
  return formats::format_gpfpd(e, status_override != 0xFF ? status_override : kStatus[(i / 2) % 4], 1.25, 9);
}

// #INSPVAXA for epoch i (height as MSL + undulation −16.75 m).
std::string inspvaxa_body(int i, double lat_deg) {
  const NavTruth t = truth(i);
  static constexpr const char* kStatus[][2] = {
      {"INS_SOLUTION_GOOD", "INS_RTKFIXED"}, {"INS_SOLUTION_GOOD", "INS_PSRSP"}, {"INS_SOLUTION_GOOD", "INS_RTKFLOAT"}, {"INS_ALIGNING", "NONE"}};
  const auto& st = kStatus[(i / 2) % 4];
  char body[512];
  std::snprintf(body, sizeof body,
                "INSPVAXA,COM1,0,73.5,FINESTEERING,%d,%lld.%03lld,00000040,4e77,43562;%s,%s,%.11f,%.11f,%.4f,-16.7500,%.4f,%.4f,%.4f,"
                "%.9f,%.9f,%.9f,0.9428,0.6688,1.4746,0.0430,0.0518,0.0521,0.944295466,0.944567084,1.000131845,3,0",
                kWeek, static_cast<long long>(tow_ms(i) / 1000), static_cast<long long>(tow_ms(i) % 1000), st[0], st[1], lat_deg,
                t.lon_deg, t.height_m + 16.75, t.vn, t.ve, t.vu, t.roll_deg, t.pitch_deg, t.heading_deg);
  return body;
}
std::string inspvaxa_line(int i) { return formats::novatel_frame(inspvaxa_body(i, truth(i).lat_deg)); }

std::string nav_line(int i) { return is_gpfpd(i) ? gpfpd_line(i) : inspvaxa_line(i); }

// $GTIMU sample i (gyro x carries i).
std::string gtimu_line(int i) {
  char body[160];
  std::snprintf(body, sizeof body, "GTIMU,%d,%lld.%03lld,%d.0000,0.0100,-0.0200,0.0010,-0.0020,1.0000,25.0", kWeek,
                static_cast<long long>(tow_ms(i) / 1000), static_cast<long long>(tow_ms(i) % 1000), i);
  return formats::nmea_frame(body);
}

// One digit of the data changed, checksum / CRC left as it was.
std::string corrupted(std::string line) {
  const auto p = line.find_first_of("123456789", 12);
  line[p] = line[p] == '1' ? '2' : '1';
  return line;
}

void expect_nav(const core::NavEpoch& e, int i) {
  SCOPED_TRACE("epoch " + std::to_string(i) + (is_gpfpd(i) ? " ($GPFPD)" : " (#INSPVAXA)"));
  const NavTruth t = truth(i);
  EXPECT_EQ(e.t, time_of(i));
  EXPECT_NEAR(core::rad_to_deg(e.lat_rad), t.lat_deg, 1e-9);
  EXPECT_NEAR(core::rad_to_deg(e.lon_rad), t.lon_deg, 1e-9);
  EXPECT_NEAR(e.height_m, t.height_m, 1e-9);
  EXPECT_NEAR(e.v_enu_mps.x(), t.ve, 1e-9);
  EXPECT_NEAR(e.v_enu_mps.y(), t.vn, 1e-9);
  EXPECT_NEAR(e.v_enu_mps.z(), t.vu, 1e-9);
  EXPECT_NEAR(core::rad_to_deg(e.heading_rad), t.heading_deg, 1e-9);
  EXPECT_NEAR(core::rad_to_deg(e.pitch_rad), t.pitch_deg, 1e-9);
  EXPECT_NEAR(core::rad_to_deg(e.roll_rad), t.roll_deg, 1e-9);
  EXPECT_EQ(e.solution, t.solution);
  if (is_gpfpd(i)) {
    EXPECT_EQ(e.satellites, 12);
  }
}

void expect_imu(const core::ImuSample& s, int i) {
  EXPECT_EQ(s.device_time_ns, time_of(i)) << "sample " << i;
  EXPECT_DOUBLE_EQ(s.gyro_radps.x(), core::dps_to_radps(i)) << "sample " << i;
  EXPECT_GT(s.host_steady_ns, 0);
}

// Samples and epochs 0…n−1 interleaved ($GTIMU i, then $GPFPD or #INSPVAXA i),
// with six bad lines among them: two damaged (checksum, CRC), two malformed
// with a valid checksum / CRC, two well-formed of kinds the links do not parse.
constexpr int kRejectedChecksum = 2, kRejectedMalformed = 2, kRejectedUnknown = 2;
std::string mixed_stream(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) {
    s += gtimu_line(i);
    s += nav_line(i);
    if (i == 1) s += corrupted(gpfpd_line(i + 100));
    if (i == 2) s += corrupted(inspvaxa_line(i + 100));
    if (i == 3) {  // a field short
      std::string body = gpfpd_line(i).substr(1);
      body.resize(body.rfind(','));
      s += formats::nmea_frame(body);
    }
    if (i == 4) s += formats::novatel_frame(inspvaxa_body(i, 95.0));  // latitude out of range
    if (i == 5) s += formats::nmea_frame("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,");
    if (i == 6) s += formats::novatel_frame("BESTPOSA,COM1,0,73.5,FINESTEERING,2300,1000.000,00000040,4e77,43562;SOL_COMPUTED,SINGLE,1,2");
  }
  return s;
}

void expect_mixed_counters(const drivers::LinkCounters& c, int n, std::size_t bytes) {
  EXPECT_EQ(c.lines_ok, 2u * n);
  EXPECT_EQ(c.nav_lines_ok, static_cast<std::uint64_t>(n));
  EXPECT_EQ(c.checksum_errors, static_cast<std::uint64_t>(kRejectedChecksum));
  EXPECT_EQ(c.malformed, static_cast<std::uint64_t>(kRejectedMalformed));
  EXPECT_EQ(c.unknown_sentences, static_cast<std::uint64_t>(kRejectedUnknown));
  EXPECT_EQ(c.overlong, 0u);
  EXPECT_EQ(c.lines_rejected, static_cast<std::uint64_t>(kRejectedChecksum + kRejectedMalformed + kRejectedUnknown));
  EXPECT_EQ(c.dropped_queue_full, 0u);
  EXPECT_EQ(c.bytes, bytes);
}

// Once the stream has ended: every epoch arrives once, in order, then next_nav
// throws naming the terminal; the same for the samples and next_imu. Returns
// the end message.
std::string expect_drained_then_ended(TerminalLink& link, int n) {
  for (int i = 0; i < n; ++i) {
    auto e = link.next_nav(5s);
    if (!e) {
      ADD_FAILURE() << "only " << i << " of " << n << " epochs arrived";
      return {};
    }
    expect_nav(*e, i);
    // Stamped with the host clocks on arrival, as samples are.
    EXPECT_GT(e->host_steady_ns, 0);
    EXPECT_GT(e->host_system_ns, 1'600'000'000'000'000'000LL);  // after 2020
  }
  std::string end;
  try {
    link.next_nav(5s);
    ADD_FAILURE() << "an epoch too many, or the end of the stream was not reported";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.device(), link.name());
    end = e.what();
  }
  for (int i = 0; i < n; ++i) {
    auto s = link.next_imu(5s);
    if (!s) {
      ADD_FAILURE() << "only " << i << " of " << n << " samples arrived";
      return end;
    }
    expect_imu(*s, i);
  }
  EXPECT_THROW(link.next_imu(5s), DeviceError) << "a sample too many, or the end was not reported";
  EXPECT_THROW(link.next_nav(10ms), DeviceError) << "it stays ended";
  return end;
}

template <class Link>
bool wait_lines_ok(const Link& link, std::uint64_t n) {
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (link.counters().lines_ok < n) {
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

bool send_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n < 0) return false;
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

// A terminal with a TCP output port: accepts one connection, sends `bytes` in
// small pieces, then hangs up.
struct TerminalServer {
  int listen_fd = -1;
  int port = 0;
  std::thread thread;

  explicit TerminalServer(std::string bytes) {
    listen_fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (listen_fd < 0 || ::bind(listen_fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd, 4) != 0 ||
        ::getsockname(listen_fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      ADD_FAILURE() << "cannot listen";
      return;
    }
    port = ntohs(a.sin_port);
    thread = std::thread([this, b = std::move(bytes)] {
      pollfd p{listen_fd, POLLIN, 0};
      if (::poll(&p, 1, 10'000) != 1) return;  // the link never connected: the test has failed already
      const int fd = ::accept(listen_fd, nullptr, nullptr);
      if (fd < 0) return;
      for (std::size_t i = 0; i < b.size(); i += 53)
        if (!send_all(fd, std::string_view(b).substr(i, 53))) break;
      ::close(fd);
    });
  }
  ~TerminalServer() {
    if (thread.joinable()) thread.join();
    if (listen_fd >= 0) ::close(listen_fd);
  }
};

// The terminal as a TCP client of the TCP server link.
struct TerminalClient {
  int fd = -1;
  explicit TerminalClient(int port) {
    fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (fd < 0 || ::connect(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) ADD_FAILURE() << "cannot connect to port " << port;
  }
  ~TerminalClient() { hang_up(); }
  bool send(std::string_view bytes) const { return send_all(fd, bytes); }
  void hang_up() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
};

// The terminal's end of a pseudo-terminal pair (the serial link opens the other).
struct Pty {
  int master = -1;
  std::string slave;
  Pty() {
    master = ::posix_openpt(O_RDWR | O_NOCTTY);
    if (master < 0 || ::grantpt(master) != 0 || ::unlockpt(master) != 0) {
      ADD_FAILURE() << "cannot create a pseudo-terminal";
      return;
    }
    if (const char* name = ::ptsname(master)) slave = name;
  }
  ~Pty() { hang_up(); }
  void write(std::string_view bytes) const {
    for (std::size_t i = 0; i < bytes.size(); i += 41) {
      std::string_view piece = bytes.substr(i, 41);
      while (!piece.empty()) {
        const ssize_t n = ::write(master, piece.data(), piece.size());
        if (n < 0) {
          ADD_FAILURE() << "write to the pty master failed";
          return;
        }
        piece.remove_prefix(static_cast<std::size_t>(n));
      }
    }
  }
  void hang_up() {
    if (master >= 0) ::close(master);
    master = -1;
  }
};

// A temporary recording, removed at the end of the test.
struct TempFile {
  std::string path;
  explicit TempFile(const std::string& content) {
    std::string templ = ::testing::TempDir() + "navcal_nav_replay_XXXXXX";
    const int fd = ::mkstemp(templ.data());
    if (fd < 0) {
      ADD_FAILURE() << "cannot create a temporary file";
      return;
    }
    ::close(fd);
    path = templ;
    std::ofstream(path, std::ios::binary) << content;
  }
  ~TempFile() {
    if (!path.empty()) std::remove(path.c_str());
  }
};

drivers::FileReplayTerminalLinkConfig replay_config(const std::string& path, double speed) {
  drivers::FileReplayTerminalLinkConfig c;
  c.path = path;
  c.speed = speed;
  return c;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

// ---------------------------------------------------------------- TCP client

TEST(TerminalNavLinks, TcpClientDeliversEpochsAndSamplesOnceInOrderThenEnds) {
  constexpr int n = 120;
  const std::string stream = mixed_stream(n);
  TerminalServer terminal(stream);
  drivers::TcpTerminalLinkConfig cfg;
  cfg.port = terminal.port;
  drivers::TcpTerminalLink link(cfg);
  link.open();
  const std::string end = expect_drained_then_ended(link, n);
  EXPECT_NE(end.find("terminal 127.0.0.1:" + std::to_string(terminal.port) + ": connection closed by the terminal"), std::string::npos)
      << end;
  expect_mixed_counters(link.counters(), n, stream.size());
}

// ---------------------------------------------------------------- TCP server

TEST(TerminalNavLinks, TcpServerDeliversEpochsAndSamplesOnceInOrderThenEnds) {
  constexpr int n = 120;
  const std::string stream = mixed_stream(n);
  drivers::TcpServerTerminalLink link(drivers::TcpServerTerminalLinkConfig{});
  link.open();
  {
    TerminalClient terminal(link.port());
    for (std::size_t i = 0; i < stream.size(); i += 61) ASSERT_TRUE(terminal.send(std::string_view(stream).substr(i, 61)));
  }  // hangs up
  const std::string end = expect_drained_then_ended(link, n);
  EXPECT_NE(end.find("connection closed by the terminal"), std::string::npos) << end;
  expect_mixed_counters(link.counters(), n, stream.size());
}

TEST(TerminalNavLinks, DiscardPendingDropsSamplesAndEpochs) {
  drivers::TcpServerTerminalLink link(drivers::TcpServerTerminalLinkConfig{});
  link.open();
  TerminalClient terminal(link.port());
  std::string before;
  for (int i = 0; i < 10; ++i) before += gtimu_line(i) + nav_line(i);
  ASSERT_TRUE(terminal.send(before));
  ASSERT_TRUE(wait_lines_ok(link, 20));
  link.discard_pending();
  EXPECT_FALSE(link.next_nav(50ms)) << "an epoch from before the discard";
  EXPECT_FALSE(link.next_imu(50ms)) << "a sample from before the discard";
  ASSERT_TRUE(terminal.send(gtimu_line(10) + nav_line(10) + nav_line(11)));
  auto e = link.next_nav(5s);
  ASSERT_TRUE(e);
  expect_nav(*e, 10);
  e = link.next_nav(5s);
  ASSERT_TRUE(e);
  expect_nav(*e, 11);
  auto s = link.next_imu(5s);
  ASSERT_TRUE(s);
  expect_imu(*s, 10);
}

TEST(TerminalNavLinks, AFullNavQueueDropsTheOldestEpochsAndCountsThem) {
  drivers::TcpServerTerminalLinkConfig cfg;
  cfg.queue_capacity = 3;
  drivers::TcpServerTerminalLink link(cfg);
  link.open();
  TerminalClient terminal(link.port());
  std::string bytes;
  for (int i = 0; i < 10; ++i) bytes += nav_line(i);
  bytes += gtimu_line(0);
  ASSERT_TRUE(terminal.send(bytes));
  ASSERT_TRUE(wait_lines_ok(link, 11));
  const auto c = link.counters();
  EXPECT_EQ(c.nav_lines_ok, 10u);
  EXPECT_EQ(c.nav_dropped_queue_full, 7u);
  EXPECT_EQ(c.dropped_queue_full, 7u) << "the sample queue has room: only epochs were dropped";
  for (int i = 7; i < 10; ++i) {
    auto e = link.next_nav(5s);
    ASSERT_TRUE(e);
    expect_nav(*e, i);
  }
  EXPECT_FALSE(link.next_nav(50ms));
  auto s = link.next_imu(5s);
  ASSERT_TRUE(s);
  expect_imu(*s, 0);
}

TEST(TerminalNavLinks, ConfiguredGpfpdStatusMapIsUsed) {
  // Status 0x07 is Unknown in the default map; this terminal documents it as
  // inertial navigation.
  drivers::TcpServerTerminalLinkConfig cfg;
  cfg.gpfpd_status.by_low_nibble[7] = NavSolution::InertialOnly;
  drivers::TcpServerTerminalLink link(cfg);
  link.open();
  drivers::TcpServerTerminalLink plain(drivers::TcpServerTerminalLinkConfig{});
  plain.open();
  TerminalClient a(link.port()), b(plain.port());
  ASSERT_TRUE(a.send(gpfpd_line(0, 0x17)));
  ASSERT_TRUE(b.send(gpfpd_line(0, 0x17)));
  auto e = link.next_nav(5s);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->solution, NavSolution::InertialOnly);
  e = plain.next_nav(5s);
  ASSERT_TRUE(e);
  EXPECT_EQ(e->solution, NavSolution::Unknown);
}

TEST(TerminalNavLinks, NextNavBeforeOpenNamesTheLink) {
  drivers::TcpServerTerminalLink link(drivers::TcpServerTerminalLinkConfig{});
  try {
    link.next_nav(10ms);
    FAIL() << "next_nav on a link never opened";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("link is not open"), std::string::npos) << e.what();
  }
}

// ---------------------------------------------------------------- serial

TEST(TerminalNavLinks, SerialDeliversEpochsAndSamplesOnceInOrderThenEnds) {
  constexpr int n = 80;
  const std::string stream = mixed_stream(n);
  Pty pty;
  ASSERT_FALSE(pty.slave.empty());
  drivers::SerialTerminalLinkConfig cfg;
  cfg.device = pty.slave;
  drivers::SerialTerminalLink link(cfg);
  link.open();
  pty.write(stream);
  ASSERT_TRUE(wait_lines_ok(link, 2u * n)) << link.counters().lines_ok;
  pty.hang_up();  // unplugged
  const std::string end = expect_drained_then_ended(link, n);
  EXPECT_NE(end.find("terminal " + pty.slave + ": port"), std::string::npos) << end;
  expect_mixed_counters(link.counters(), n, stream.size());
}

// ---------------------------------------------------------------- file replay

TEST(TerminalNavLinks, FileReplayDeliversAMixedRecordingOnceInOrderThenEnds) {
  constexpr int n = 150;
  const std::string stream = mixed_stream(n);
  TempFile f(stream);
  drivers::FileReplayTerminalLink link(replay_config(f.path, 0.0));
  link.open();
  const std::string end = expect_drained_then_ended(link, n);
  EXPECT_NE(end.find("terminal replay " + f.path + ": replay ended (end of file after 150 samples and 150 navigation epochs)"),
            std::string::npos)
      << end;
  expect_mixed_counters(link.counters(), n, stream.size());
}

TEST(TerminalNavLinks, FileReplayPacesANavRecordingByItsEpochTimeTags) {
  constexpr int n = 11;  // 10 Hz: time tags span 1.0 s
  std::string nav;
  for (int i = 0; i < n; ++i) nav += nav_line(i);
  TempFile f(nav);
  drivers::FileReplayTerminalLink link(replay_config(f.path, 1.0));
  const auto t0 = std::chrono::steady_clock::now();
  link.open();
  std::vector<double> arrival_s;
  for (int i = 0; i < n; ++i) {
    auto e = link.next_nav(5s);
    ASSERT_TRUE(e) << "epoch " << i;
    arrival_s.push_back(seconds_since(t0));
    expect_nav(*e, i);
  }
  // Lower bounds only: a loaded machine may deliver late, never early.
  EXPECT_GE(arrival_s.back(), 0.9) << "the replay is not paced by the epochs' time tags";
  EXPECT_GE(arrival_s.back() - arrival_s.front(), 0.9) << "delivered in a burst";
  try {
    link.next_nav(5s);
    FAIL() << "the replay did not end";
  } catch (const DeviceError& e) {
    EXPECT_NE(std::string(e.what()).find("replay ended (end of file after 0 samples and 11 navigation epochs)"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(link.counters().nav_lines_ok, 11u);
}

TEST(TerminalNavLinks, FileReplayPacesSamplesAndEpochsOnOneTimeline) {
  constexpr int n = 11;
  std::string mixed;
  for (int i = 0; i < n; ++i) mixed += gtimu_line(i) + nav_line(i);
  TempFile f(mixed);
  drivers::FileReplayTerminalLink link(replay_config(f.path, 2.0));
  const auto t0 = std::chrono::steady_clock::now();
  link.open();
  for (int i = 0; i < n; ++i) {
    auto e = link.next_nav(5s);
    ASSERT_TRUE(e) << "epoch " << i;
    expect_nav(*e, i);
  }
  EXPECT_GE(seconds_since(t0), 0.45) << "1.0 s of time tags at 2× is still paced";
  for (int i = 0; i < n; ++i) {
    auto s = link.next_imu(5s);
    ASSERT_TRUE(s) << "sample " << i;
    expect_imu(*s, i);
  }
  EXPECT_THROW(link.next_imu(5s), DeviceError);
}

TEST(TerminalNavLinks, FileReplayAtSpeedZeroWaitsForASlowNavConsumer) {
  constexpr int n = 200;
  std::string nav;
  for (int i = 0; i < n; ++i) nav += nav_line(i);
  TempFile f(nav);
  auto cfg = replay_config(f.path, 0.0);
  cfg.queue_capacity = 10;
  drivers::FileReplayTerminalLink link(cfg);
  link.open();
  std::this_thread::sleep_for(200ms);  // the consumer is late
  EXPECT_LE(link.counters().nav_lines_ok, 10u) << "the replay ran ahead of a full queue";
  for (int i = 0; i < n; ++i) {
    auto e = link.next_nav(5s);
    ASSERT_TRUE(e) << "epoch " << i;
    expect_nav(*e, i);
  }
  EXPECT_THROW(link.next_nav(5s), DeviceError);
  EXPECT_EQ(link.counters().dropped_queue_full, 0u);
}

TEST(TerminalNavLinks, FileReplayDeliversALastEpochWithoutNewline) {
  std::string nav = nav_line(0) + inspvaxa_line(1);
  nav.resize(nav.size() - 2);  // no "\r\n" after the last log
  TempFile f(nav);
  drivers::FileReplayTerminalLink link(replay_config(f.path, 0.0));
  link.open();
  for (int i = 0; i < 2; ++i) {
    auto e = link.next_nav(5s);
    ASSERT_TRUE(e) << "epoch " << i;
    expect_nav(*e, i);
  }
  EXPECT_THROW(link.next_nav(5s), DeviceError);
}
