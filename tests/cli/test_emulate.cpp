// `navcal emulate turntable|terminal` as a lab's own software sees it: the real
// binary, spoken to over its wire protocol from a plain socket.
#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <sstream>
#include <string>
#include <vector>

extern char** environ;

namespace {

/// One `navcal emulate …` process: started with its stdout on a pipe, its
/// endpoint read from the first line, stopped with SIGTERM.
class Emulator {
 public:
  explicit Emulator(std::vector<std::string> args) {
    int fds[2];
    if (pipe(fds) != 0) throw std::runtime_error("pipe");
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_adddup2(&fa, fds[1], STDOUT_FILENO);
    posix_spawn_file_actions_addclose(&fa, fds[0]);
    std::vector<std::string> all{NAVCAL_BIN};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, NAVCAL_BIN, &fa, nullptr, argv.data(), environ) != 0) throw std::runtime_error("spawn");
    posix_spawn_file_actions_destroy(&fa);
    close(fds[1]);
    out_ = fds[0];
  }
  ~Emulator() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    if (out_ >= 0) close(out_);
  }
  /// The first line of stdout (within `timeout_ms`), "" if none.
  std::string first_line(int timeout_ms = 5000) {
    std::string line;
    const auto end = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    while (std::chrono::steady_clock::now() < end) {
      pollfd p{out_, POLLIN, 0};
      if (poll(&p, 1, 100) <= 0) continue;
      char c;
      if (read(out_, &c, 1) != 1) break;
      if (c == '\n') return line;
      line += c;
    }
    return line;
  }
  /// SIGTERM, then the exit status (or −1 when it did not exit within 5 s).
  int stop() {
    kill(pid_, SIGTERM);
    for (int i = 0; i < 500; ++i) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        pid_ = -1;
        return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
      }
      usleep(10'000);
    }
    return -1;
  }

 private:
  pid_t pid_ = -1;
  int out_ = -1;
};

int port_of(const std::string& line) {
  const auto at = line.find("127.0.0.1:");
  if (at == std::string::npos) return -1;
  return std::stoi(line.substr(at + 10));
}

int connect_to(int port) {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    close(s);
    return -1;
  }
  timeval tv{5, 0};
  setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  return s;
}

std::string read_some(int s, std::size_t want) {
  std::string got;
  char buf[4096];
  while (got.size() < want) {
    const ssize_t n = recv(s, buf, sizeof buf, 0);
    if (n <= 0) break;
    got.append(buf, static_cast<std::size_t>(n));
  }
  return got;
}

std::vector<double> fields(const std::string& sentence) {
  std::vector<double> f;
  std::stringstream ss(sentence.substr(0, sentence.find('*')));
  std::string c;
  std::getline(ss, c, ',');  // $GTIMU
  while (std::getline(ss, c, ',')) f.push_back(std::stod(c));
  return f;
}

// Guards: the standalone terminal sits level and at rest: every line a
// "\r\n"-terminated $GTIMU with a valid checksum, gravity on +z and the earth rate
// split over north (y, plate x east) and up at the given latitude; it stops
// cleanly on SIGTERM.
TEST(Emulate, TerminalStreamsAtRestOnTheBench) {
  Emulator e({"emulate", "terminal", "--listen", "127.0.0.1:0", "--latitude-deg", "30", "--rate-hz", "200"});
  const std::string banner = e.first_line();
  const int port = port_of(banner);
  ASSERT_GT(port, 0) << banner;
  const int s = connect_to(port);
  ASSERT_GE(s, 0);
  const std::string text = read_some(s, 40 * 80);
  close(s);
  std::vector<std::string> lines;
  for (std::size_t b = 0, e2; (e2 = text.find("\r\n", b)) != std::string::npos; b = e2 + 2) lines.push_back(text.substr(b, e2 - b));
  ASSERT_GE(lines.size(), 20u) << text;
  double gy = 0, gz = 0, az = 0;
  int n = 0;
  for (std::size_t i = 1; i < lines.size(); ++i) {  // the first may be cut by the connection
    const std::string& l = lines[i];
    ASSERT_EQ(l.rfind("$GTIMU,", 0), 0u) << l;
    const auto star = l.find('*');
    ASSERT_NE(star, std::string::npos);
    unsigned sum = 0;
    for (std::size_t k = 1; k < star; ++k) sum ^= static_cast<unsigned char>(l[k]);
    EXPECT_EQ(std::stoul(l.substr(star + 1), nullptr, 16), sum) << l;
    const auto f = fields(l);
    ASSERT_EQ(f.size(), 9u) << l;
    gy += f[3], gz += f[4], az += f[7];
    ++n;
  }
  const double earth_dps = 15.041067 / 3600.0, lat = 30.0 * M_PI / 180.0;
  EXPECT_NEAR(gy / n, earth_dps * std::cos(lat), 2e-4);
  EXPECT_NEAR(gz / n, earth_dps * std::sin(lat), 2e-4);
  EXPECT_NEAR(az / n, 1.0, 0.003);  // normal gravity in units of g₀
  EXPECT_EQ(e.stop(), 0);
}

// Guards: the standalone turntable answers Modbus TCP from a client written here
// from the frame layout (not libmodbus): map version and three axes in the input
// registers; and bad flags exit 2.
TEST(Emulate, TurntableAnswersModbusTcp) {
  Emulator e({"emulate", "turntable", "--listen", "127.0.0.1:0", "--watchdog-ms", "500"});
  const std::string banner = e.first_line();
  const int port = port_of(banner);
  ASSERT_GT(port, 0) << banner;
  EXPECT_NE(banner.find("caltt-3"), std::string::npos) << banner;
  const int s = connect_to(port);
  ASSERT_GE(s, 0);
  // MBAP: transaction 7, protocol 0, length 6, unit 1; PDU: read input registers (4), address 0, count 10.
  const std::array<std::uint8_t, 12> req{0, 7, 0, 0, 0, 6, 1, 4, 0, 0, 0, 10};
  ASSERT_EQ(send(s, req.data(), req.size(), 0), static_cast<ssize_t>(req.size()));
  const std::string rep = read_some(s, 9 + 20);
  close(s);
  ASSERT_EQ(rep.size(), 29u);
  const auto u8 = [&](std::size_t i) { return static_cast<unsigned>(static_cast<unsigned char>(rep[i])); };
  EXPECT_EQ(u8(0) << 8 | u8(1), 7u);  // transaction echoed
  EXPECT_EQ(u8(7), 4u);               // function
  EXPECT_EQ(u8(8), 20u);              // byte count
  const auto reg = [&](int r) { return u8(9 + 2 * r) << 8 | u8(10 + 2 * r); };
  EXPECT_GE(reg(0), 1u);   // MAP_VERSION
  EXPECT_EQ(reg(9), 3u);   // NUM_AXES
  EXPECT_EQ(e.stop(), 0);

  for (const char* bad : {"--watchdog-ms 10", "--speed 0", "--listen nohost"}) {
    std::string cmd = std::string("'") + NAVCAL_BIN + "' emulate turntable --listen 127.0.0.1:0 " + bad + " >/dev/null 2>&1";
    if (std::string(bad).rfind("--listen", 0) == 0)
      cmd = std::string("'") + NAVCAL_BIN + "' emulate turntable " + bad + " >/dev/null 2>&1";
    const int rc = std::system(cmd.c_str());
    EXPECT_EQ(WEXITSTATUS(rc), 2) << bad;
  }
}

// Guards: the standalone simulator answers GSIM/1 on its control port (a JSON
// line per request, the reply naming the request id and the state), refuses a
// command in the wrong state naming it, has its IMU port open, and stops cleanly.
TEST(Emulate, SimulatorAnswersGsim1) {
  Emulator e({"emulate", "simulator", "--listen", "127.0.0.1:0", "--speed", "10"});
  const std::string banner = e.first_line();
  const int port = port_of(banner);
  ASSERT_GT(port, 0) << banner;
  EXPECT_NE(banner.find("gsim-1"), std::string::npos) << banner;
  const auto imu_at = banner.find("IMU output on 127.0.0.1:");
  ASSERT_NE(imu_at, std::string::npos) << banner;
  const int imu_port = port_of(banner.substr(imu_at));
  ASSERT_GT(imu_port, 0) << banner;
  const int imu = connect_to(imu_port);
  EXPECT_GE(imu, 0) << "the IMU output port accepts a connection";
  if (imu >= 0) close(imu);

  const int s = connect_to(port);
  ASSERT_GE(s, 0);
  const std::string reqs = "{\"id\": 7, \"cmd\": \"IDN\"}\n{\"id\": 8, \"cmd\": \"RUN\"}\n";
  ASSERT_EQ(send(s, reqs.data(), reqs.size(), 0), static_cast<ssize_t>(reqs.size()));
  std::string got;
  while (std::count(got.begin(), got.end(), '\n') < 2) {
    const std::string more = read_some(s, 1);
    if (more.empty()) break;
    got += more;
  }
  close(s);
  std::stringstream lines(got);
  std::string idn, run;
  std::getline(lines, idn);
  std::getline(lines, run);
  EXPECT_NE(idn.find("\"id\":7"), std::string::npos) << idn;
  EXPECT_NE(idn.find("\"ok\":true"), std::string::npos) << idn;
  EXPECT_NE(idn.find("GSIM-1"), std::string::npos) << idn;
  EXPECT_NE(run.find("\"id\":8"), std::string::npos) << run;
  EXPECT_NE(run.find("\"ok\":false"), std::string::npos) << run;
  EXPECT_NE(run.find("RUN needs state armed"), std::string::npos) << run;
  EXPECT_EQ(e.stop(), 0);

  for (const char* bad : {"--speed 0", "--imu-listen 127.0.0.1:0 --no-imu-port", "--imu-listen 10.1.2.3:0"}) {
    const std::string cmd = std::string("'") + NAVCAL_BIN + "' emulate simulator --listen 127.0.0.1:0 " + bad + " >/dev/null 2>&1";
    EXPECT_EQ(WEXITSTATUS(std::system(cmd.c_str())), 2) << bad;
  }
}

}  // namespace
