// TerminalControl (the driver side of the terminal's $NCSDK control link)
// against a small fake SDK server written here: POSIX sockets, one thread,
// replies scripted per test.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/formats/nmea.hpp"
#include "navcal/drivers/terminal_control.hpp"

using namespace navcal;
using namespace std::chrono_literals;
using drivers::DeviceError;
using drivers::ImuSource;
using drivers::OutputFormat;
using drivers::TerminalControl;
using drivers::TerminalControlConfig;
using drivers::TerminalNavState;
namespace formats = drivers::formats;

namespace {

// What the fake terminal does with one request line ("$NCSDK,…*hh", no
// terminator): bytes to send back ("" = say nothing), or nullopt = hang up.
using Script = std::function<std::optional<std::string>(const std::string& request)>;

std::string reply(const std::string& body) { return formats::nmea_frame(body); }

// The request body between '$' and '*', or "" when the checksum is wrong.
std::string body_of(const std::string& request) {
  const auto c = formats::check_nmea(request);
  return c.error == formats::ParseError::None ? std::string(c.body) : std::string();
}

std::vector<std::string> fields(const std::string& body) {
  std::vector<std::string> f;
  std::size_t start = 0;
  for (;;) {
    const auto comma = body.find(',', start);
    f.push_back(body.substr(start, comma - start));
    if (comma == std::string::npos) return f;
    start = comma + 1;
  }
}

class FakeSdkServer {
 public:
  explicit FakeSdkServer(Script script) : script_(std::move(script)) {
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (listen_fd_ < 0 || ::bind(listen_fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 4) != 0 ||
        ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      ADD_FAILURE() << "cannot listen";
      return;
    }
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] { run(); });
  }
  ~FakeSdkServer() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (listen_fd_ >= 0) ::close(listen_fd_);
  }
  int port() const { return port_; }
  std::vector<std::string> requests() const {
    std::lock_guard lk(mu_);
    return requests_;
  }

 private:
  // Serves connections one after the other until the test ends.
  void run() {
    while (!stop_) {
      pollfd p{listen_fd_, POLLIN, 0};
      if (::poll(&p, 1, 50) != 1) continue;
      const int fd = ::accept(listen_fd_, nullptr, nullptr);
      if (fd < 0) continue;
      serve(fd);
      ::close(fd);
    }
  }
  void serve(int fd) {
    std::string rx;
    while (!stop_) {
      pollfd p{fd, POLLIN, 0};
      if (::poll(&p, 1, 50) != 1) continue;
      char buf[512];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n <= 0) return;  // the driver closed
      rx.append(buf, static_cast<std::size_t>(n));
      for (auto nl = rx.find("\r\n"); nl != std::string::npos; nl = rx.find("\r\n")) {
        const std::string line = rx.substr(0, nl);
        rx.erase(0, nl + 2);
        {
          std::lock_guard lk(mu_);
          requests_.push_back(line);
        }
        const auto out = script_(line);
        if (!out) return;  // hang up
        // In two pieces: the driver must assemble a reply split across reads.
        const std::size_t half = out->size() / 2;
        ::send(fd, out->data(), half, MSG_NOSIGNAL);
        std::this_thread::sleep_for(2ms);
        ::send(fd, out->data() + half, out->size() - half, MSG_NOSIGNAL);
      }
    }
  }

  Script script_;
  int listen_fd_ = -1;
  int port_ = 0;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  mutable std::mutex mu_;
  std::vector<std::string> requests_;
};

// A terminal that follows the protocol: state kept across requests.
struct ProtocolTerminal {
  std::string imu = "INTERNAL", format = "GTIMU", rate = "100";
  std::uint64_t sent = 4321;
  std::optional<std::string> operator()(const std::string& request) {
    const std::string body = body_of(request);
    if (body.empty()) return reply("NCSDK,ERR,?,bad checksum");
    const auto f = fields(body);
    if (f[0] != "NCSDK" || f.size() < 2) return reply("NCSDK,ERR,?,not an NCSDK request");
    const std::string& cmd = f[1];
    if (cmd == "IDN" && f.size() == 2) return reply("NCSDK,OK,IDN,NavTech,NT-300,SN00042,2.1.7");
    if (cmd == "IMU" && f.size() == 3 && (f[2] == "INTERNAL" || f[2] == "EXTERNAL")) {
      imu = f[2];
      return reply("NCSDK,OK,IMU," + imu);
    }
    if (cmd == "OUTPUT" && f.size() == 4) {
      format = f[2];
      rate = f[3];
      return reply("NCSDK,OK,OUTPUT," + format + "," + rate);
    }
    if (cmd == "STATUS" && f.size() == 2) return reply("NCSDK,OK,STATUS," + imu + "," + format + "," + rate + ",GNSS," + std::to_string(sent));
    if (cmd == "RESET" && f.size() == 2) return reply("NCSDK,OK,RESET");
    return reply("NCSDK,ERR," + cmd + ",unknown command or wrong arguments");
  }
};

TerminalControlConfig config_for(int port, int request_timeout_ms = 5000) {
  TerminalControlConfig c;
  c.port = port;
  c.request_timeout_ms = request_timeout_ms;
  return c;
}

// Runs `f`, expects a DeviceError from `tc` whose message contains every one of `parts`.
template <class F>
void expect_error(const TerminalControl& tc, F&& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "no DeviceError";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.device(), tc.name());
    const std::string what = e.what();
    EXPECT_EQ(what.rfind(tc.name() + ": ", 0), 0u) << what;
    for (const auto& p : parts) EXPECT_NE(what.find(p), std::string::npos) << "\"" << what << "\" does not contain \"" << p << "\"";
  }
}

}  // namespace

TEST(TerminalControl, HappyPathSpeaksTheProtocol) {
  FakeSdkServer server{ProtocolTerminal{}};
  TerminalControl tc(config_for(server.port()));
  EXPECT_EQ(tc.name(), "terminal control 127.0.0.1:" + std::to_string(server.port()));
  EXPECT_FALSE(tc.connected());
  tc.connect();
  EXPECT_TRUE(tc.connected());

  const auto id = tc.identify();
  EXPECT_EQ(id.vendor, "NavTech");
  EXPECT_EQ(id.model, "NT-300");
  EXPECT_EQ(id.serial, "SN00042");
  EXPECT_EQ(id.firmware, "2.1.7");

  auto s = tc.status();
  EXPECT_EQ(s.imu, ImuSource::Internal);
  EXPECT_EQ(s.format, OutputFormat::Gtimu);
  EXPECT_DOUBLE_EQ(s.rate_hz, 100.0);

  tc.select_imu(ImuSource::External);
  tc.set_output(OutputFormat::Gpfpd, 200.0);
  s = tc.status();
  EXPECT_EQ(s.imu, ImuSource::External);
  EXPECT_EQ(s.format, OutputFormat::Gpfpd);
  EXPECT_DOUBLE_EQ(s.rate_hz, 200.0);
  EXPECT_EQ(s.nav, TerminalNavState::Gnss);
  EXPECT_EQ(s.sentences_sent, 4321u);

  tc.set_output(OutputFormat::Inspvaxa, 12.5);
  tc.set_output(OutputFormat::Gtimu, 2000.0);  // the limits themselves are allowed
  tc.set_output(OutputFormat::Gtimu, 1.0);
  tc.select_imu(ImuSource::Internal);
  tc.reset_navigation();

  // Exactly these lines went out, each with a valid checksum.
  const std::vector<std::string> want = {"NCSDK,IDN",          "NCSDK,STATUS",          "NCSDK,IMU,EXTERNAL",
                                         "NCSDK,OUTPUT,GPFPD,200", "NCSDK,STATUS",        "NCSDK,OUTPUT,INSPVAXA,12.5",
                                         "NCSDK,OUTPUT,GTIMU,2000", "NCSDK,OUTPUT,GTIMU,1", "NCSDK,IMU,INTERNAL",
                                         "NCSDK,RESET"};
  const auto got = server.requests();
  ASSERT_EQ(got.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_EQ(body_of(got[i]), want[i]) << "request " << i << ": " << got[i];
    EXPECT_EQ(got[i] + "\r\n", formats::nmea_frame(want[i]));
  }
  tc.close();
  EXPECT_FALSE(tc.connected());
}

TEST(TerminalControl, ErrReplyCarriesTheTerminalsMessageAndTheLinkStaysUsable) {
  ProtocolTerminal good;
  FakeSdkServer server{[&](const std::string& req) -> std::optional<std::string> {
    if (body_of(req).rfind("NCSDK,OUTPUT,", 0) == 0) return reply("NCSDK,ERR,OUTPUT,rate above the INSPVAXA limit of 200 Hz");
    if (body_of(req) == "NCSDK,IMU,EXTERNAL") return reply("NCSDK,ERR,IMU,no external IMU input connected");
    return good(req);
  }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.set_output(OutputFormat::Inspvaxa, 100.0); },
               {"OUTPUT,INSPVAXA,100", "refused by the terminal", "rate above the INSPVAXA limit of 200 Hz"});
  expect_error(tc, [&] { tc.select_imu(ImuSource::External); }, {"IMU,EXTERNAL", "refused", "no external IMU input connected"});
  EXPECT_TRUE(tc.connected());
  EXPECT_EQ(tc.identify().model, "NT-300") << "an ERR reply leaves the link in step";
}

TEST(TerminalControl, RateOutsideTheLimitsIsRefusedBeforeAnythingIsSent) {
  FakeSdkServer server{ProtocolTerminal{}};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gpfpd, 201.0); }, {"OUTPUT,GPFPD", "201 Hz", "1…200 Hz", "not sent"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Inspvaxa, 500.0); }, {"OUTPUT,INSPVAXA", "1…200 Hz"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gtimu, 2000.5); }, {"OUTPUT,GTIMU", "1…2000 Hz"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gtimu, 0.5); }, {"0.5 Hz", "1…2000 Hz"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gtimu, std::nan("")); }, {"not a number", "1…2000 Hz"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gpfpd, INFINITY); }, {"rate inf Hz", "1…200 Hz"});
  EXPECT_TRUE(server.requests().empty()) << "a refused rate reached the terminal";
  EXPECT_EQ(drivers::max_output_rate_hz(OutputFormat::Gtimu), 2000.0);
  EXPECT_EQ(drivers::max_output_rate_hz(OutputFormat::Gpfpd), 200.0);
  EXPECT_EQ(drivers::min_output_rate_hz(OutputFormat::Inspvaxa), 1.0);
}

TEST(TerminalControl, BadChecksumReplyIsAnErrorNamingTheCommand) {
  ProtocolTerminal good;
  FakeSdkServer server{[&](const std::string& req) -> std::optional<std::string> {
    if (body_of(req) == "NCSDK,IDN") {
      std::string r = reply("NCSDK,OK,IDN,NavTech,NT-300,SN00042,2.1.7");
      r[r.find("NT-300")] = 'M';  // damaged in transit, checksum as sent
      return r;
    }
    if (body_of(req) == "NCSDK,RESET") return std::string("$NCSDK,OK,RESET\r\n");  // no checksum at all
    return good(req);
  }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.identify(); }, {"IDN", "bad checksum", "MT-300"});
  expect_error(tc, [&] { tc.reset_navigation(); }, {"RESET", "without a checksum"});
  EXPECT_TRUE(tc.connected()) << "one damaged line for one request: still in step";
  EXPECT_EQ(tc.status().sentences_sent, 4321u);
}

TEST(TerminalControl, ReplyForAnotherCommandIsAnErrorAndClosesTheLink) {
  FakeSdkServer server{[](const std::string&) -> std::optional<std::string> { return reply("NCSDK,OK,RESET"); }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.status(); }, {"STATUS", "reply for another command (RESET)"});
  EXPECT_FALSE(tc.connected());
  expect_error(tc, [&] { tc.identify(); }, {"IDN", "not connected"});
  tc.connect();  // again
  EXPECT_NO_THROW(tc.reset_navigation());
}

TEST(TerminalControl, RepliesWithWrongValuesAreErrors) {
  FakeSdkServer server{[](const std::string& req) -> std::optional<std::string> {
    const std::string b = body_of(req);
    if (b == "NCSDK,IDN") return reply("NCSDK,OK,IDN,NavTech,NT-300");  // two values short
    if (b == "NCSDK,IMU,EXTERNAL") return reply("NCSDK,OK,IMU,INTERNAL");  // did not switch
    if (b.rfind("NCSDK,OUTPUT", 0) == 0) return reply("NCSDK,OK,OUTPUT,GPFPD,50");  // another rate
    if (b == "NCSDK,STATUS") return reply("NCSDK,OK,STATUS,EXTERNAL,GPFPD,100,FLYING,12");
    if (b == "NCSDK,RESET") return std::string("garbage\r\n");
    return reply("NCSDK,ERR,?,unexpected");
  }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.identify(); }, {"IDN", "unexpected reply", "4 values expected"});
  expect_error(tc, [&] { tc.select_imu(ImuSource::External); }, {"IMU,EXTERNAL", "must confirm EXTERNAL"});
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gpfpd, 100.0); }, {"OUTPUT,GPFPD,100", "must confirm GPFPD,100"});
  expect_error(tc, [&] { tc.status(); }, {"STATUS", "nav 'FLYING'"});
  expect_error(tc, [&] { tc.reset_navigation(); }, {"RESET", "not an NMEA line", "'garbage'"});
}

TEST(TerminalControl, NoReplyTimesOutNamingTheCommandAndClosesTheLink) {
  FakeSdkServer server{[](const std::string&) -> std::optional<std::string> { return std::string(); }};
  TerminalControl tc(config_for(server.port(), 300));
  tc.connect();
  expect_error(tc, [&] { tc.set_output(OutputFormat::Gtimu, 400.0); }, {"OUTPUT,GTIMU,400", "no reply within 300 ms"});
  EXPECT_FALSE(tc.connected()) << "a late reply must not be taken for the next request's";
  EXPECT_EQ(server.requests().size(), 1u);
}

TEST(TerminalControl, OverlongReplyIsRefused) {
  FakeSdkServer server{[](const std::string&) -> std::optional<std::string> { return std::string(400, 'x'); }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.identify(); }, {"IDN", "longer than 256 bytes"});
  EXPECT_FALSE(tc.connected());
}

TEST(TerminalControl, ServerHangingUpIsAnErrorNamingTheCommand) {
  FakeSdkServer server{[](const std::string&) -> std::optional<std::string> { return std::nullopt; }};
  TerminalControl tc(config_for(server.port()));
  tc.connect();
  expect_error(tc, [&] { tc.reset_navigation(); }, {"RESET", "closed by the terminal"});
  EXPECT_FALSE(tc.connected());
}

TEST(TerminalControl, ConnectionRefusedNamesTheControlLink) {
  // A port with nothing listening: bound, then closed again.
  const int s = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof a;
  ASSERT_EQ(::bind(s, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0);
  ASSERT_EQ(::getsockname(s, reinterpret_cast<sockaddr*>(&a), &len), 0);
  const int port = ntohs(a.sin_port);
  ::close(s);
  TerminalControl tc(config_for(port));
  expect_error(tc, [&] { tc.connect(); }, {"terminal control 127.0.0.1:" + std::to_string(port), "cannot connect", "refused"});
  EXPECT_FALSE(tc.connected());
}

TEST(TerminalControl, CallsBeforeConnectAndBadConfigsAreErrors) {
  TerminalControl tc(config_for(5001));
  expect_error(tc, [&] { tc.status(); }, {"STATUS", "not connected (call connect() first)"});
  TerminalControl bad_port(config_for(0));
  expect_error(bad_port, [&] { bad_port.connect(); }, {"port must be within 1…65535"});
  TerminalControl bad_timeout(config_for(5001, 0));
  expect_error(bad_timeout, [&] { bad_timeout.connect(); }, {"request timeout must be > 0 ms"});
}
