#include "navcal/drivers/terminal_control.hpp"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <vector>

#include "navcal/drivers/device_error.hpp"
#include "navcal/drivers/formats/nmea.hpp"

namespace navcal::drivers {

namespace {

using Clock = std::chrono::steady_clock;

/// The protocol's line cap [bytes], terminator excluded.
constexpr std::size_t kMaxLine = 256;

std::string rate_text(double hz) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, hz);  // shortest form that reads back exactly: "200", "12.5"
  return std::string(buf, r.ptr);
}

// A reply line quoted in an error: printable, and short.
std::string quoted(std::string_view line) {
  std::string s = "'";
  for (std::size_t i = 0; i < line.size() && i < 96; ++i) {
    const auto c = static_cast<unsigned char>(line[i]);
    s.push_back(c >= 0x20 && c < 0x7F ? static_cast<char>(c) : '?');
  }
  if (line.size() > 96) s += "…";
  return s + "'";
}

std::vector<std::string_view> split(std::string_view s) {
  std::vector<std::string_view> f;
  for (;;) {
    const auto comma = s.find(',');
    f.push_back(s.substr(0, comma));
    if (comma == std::string_view::npos) return f;
    s.remove_prefix(comma + 1);
  }
}

std::optional<ImuSource> imu_source_from(std::string_view s) {
  if (s == "INTERNAL") return ImuSource::Internal;
  if (s == "EXTERNAL") return ImuSource::External;
  return std::nullopt;
}

std::optional<OutputFormat> output_format_from(std::string_view s) {
  if (s == "GTIMU") return OutputFormat::Gtimu;
  if (s == "GPFPD") return OutputFormat::Gpfpd;
  if (s == "INSPVAXA") return OutputFormat::Inspvaxa;
  return std::nullopt;
}

std::optional<TerminalNavState> nav_state_from(std::string_view s) {
  if (s == "INERTIAL") return TerminalNavState::Inertial;
  if (s == "GNSS") return TerminalNavState::Gnss;
  if (s == "RTK") return TerminalNavState::Rtk;
  if (s == "ALIGNING") return TerminalNavState::Aligning;
  return std::nullopt;
}

std::optional<double> rate_from(std::string_view s) {
  double v = 0.0;
  const auto r = std::from_chars(s.data(), s.data() + s.size(), v);
  if (r.ec != std::errc() || r.ptr != s.data() + s.size() || !std::isfinite(v)) return std::nullopt;
  return v;
}

bool same_rate(double a, double b) { return std::fabs(a - b) <= 1e-9 * std::max(1.0, std::fabs(b)); }

int remaining_ms(Clock::time_point deadline) {
  const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left <= 0 ? 0 : static_cast<int>(left) + 1;  // +1: poll rounds down; never return before the deadline
}

}  // namespace

std::string_view to_string(ImuSource s) { return s == ImuSource::Internal ? "INTERNAL" : "EXTERNAL"; }

std::string_view to_string(OutputFormat f) {
  switch (f) {
    case OutputFormat::Gtimu: return "GTIMU";
    case OutputFormat::Gpfpd: return "GPFPD";
    case OutputFormat::Inspvaxa: return "INSPVAXA";
  }
  return "?";
}

std::string_view to_string(TerminalNavState s) {
  switch (s) {
    case TerminalNavState::Inertial: return "INERTIAL";
    case TerminalNavState::Gnss: return "GNSS";
    case TerminalNavState::Rtk: return "RTK";
    case TerminalNavState::Aligning: return "ALIGNING";
  }
  return "?";
}

double min_output_rate_hz(OutputFormat) { return 1.0; }

double max_output_rate_hz(OutputFormat f) { return f == OutputFormat::Gtimu ? 2000.0 : 200.0; }

struct TerminalControl::Impl {
  TerminalControlConfig cfg;
  std::string name;
  int fd = -1;
  std::string rx;  ///< bytes received and not yet taken as a reply

  explicit Impl(TerminalControlConfig c)
      : cfg(std::move(c)), name("terminal control " + cfg.host + ":" + std::to_string(cfg.port)) {}

  void drop() noexcept {
    if (fd >= 0) ::close(fd);
    fd = -1;
    rx.clear();
  }

  // Closes the link (the request/reply sequence can no longer be trusted) and throws.
  [[noreturn]] void fail_closed(const std::string& what) {
    drop();
    throw DeviceError(name, what);
  }

  // One TCP connection attempt to `ai` until `deadline`; the errno on failure.
  int try_connect(const addrinfo& ai, Clock::time_point deadline) {
    const int s = ::socket(ai.ai_family, ai.ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, ai.ai_protocol);
    if (s < 0) return errno;
    int err = 0;
    if (::connect(s, ai.ai_addr, ai.ai_addrlen) != 0) {
      err = errno;
      if (err == EINPROGRESS) {
        pollfd p{s, POLLOUT, 0};
        int n;
        do n = ::poll(&p, 1, remaining_ms(deadline));
        while (n < 0 && errno == EINTR);
        if (n == 0) {
          err = ETIMEDOUT;
        } else if (n < 0) {
          err = errno;
        } else {
          socklen_t len = sizeof err;
          if (::getsockopt(s, SOL_SOCKET, SO_ERROR, &err, &len) != 0) err = errno;
        }
      }
    }
    if (err != 0) {
      ::close(s);
      return err;
    }
    const int one = 1;
    ::setsockopt(s, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    fd = s;
    return 0;
  }

  void send_all(const std::string& what, std::string_view bytes, Clock::time_point deadline) {
    while (!bytes.empty()) {
      const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
      if (n >= 0) {
        bytes.remove_prefix(static_cast<std::size_t>(n));
        continue;
      }
      if (errno == EINTR) continue;
      if (errno == EAGAIN || errno == EWOULDBLOCK) {
        pollfd p{fd, POLLOUT, 0};
        const int r = ::poll(&p, 1, remaining_ms(deadline));
        if (r == 0) fail_closed(what + ": request not sent within " + std::to_string(cfg.request_timeout_ms) + " ms");
        continue;
      }
      if (errno == EPIPE || errno == ECONNRESET) fail_closed(what + ": connection closed by the terminal");
      fail_closed(what + ": cannot send the request (" + std::strerror(errno) + ")");
    }
  }

  // The next whole line ("\r\n" or "\n" stripped) by `deadline`.
  std::string read_line(const std::string& what, Clock::time_point deadline) {
    for (;;) {
      const auto nl = rx.find('\n');
      if (nl != std::string::npos) {
        std::string line = rx.substr(0, nl);
        rx.erase(0, nl + 1);
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (line.size() > kMaxLine)
          fail_closed(what + ": reply longer than " + std::to_string(kMaxLine) + " bytes (" + std::to_string(line.size()) + ")");
        return line;
      }
      if (rx.size() > kMaxLine + 1)
        fail_closed(what + ": reply longer than " + std::to_string(kMaxLine) + " bytes without a line end");
      pollfd p{fd, POLLIN, 0};
      const int r = ::poll(&p, 1, remaining_ms(deadline));
      if (r < 0 && errno == EINTR) continue;
      if (r == 0) fail_closed(what + ": no reply within " + std::to_string(cfg.request_timeout_ms) + " ms");
      if (r < 0) fail_closed(what + ": cannot wait for the reply (" + std::strerror(errno) + ")");
      char buf[512];
      const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
      if (n == 0) fail_closed(what + ": connection closed by the terminal before it replied");
      if (n < 0) {
        if (errno == EINTR || errno == EAGAIN || errno == EWOULDBLOCK) continue;
        if (errno == ECONNRESET) fail_closed(what + ": connection reset by the terminal before it replied");
        fail_closed(what + ": cannot read the reply (" + std::strerror(errno) + ")");
      }
      rx.append(buf, static_cast<std::size_t>(n));
    }
  }

  // Sends "$NCSDK,<cmd>[,<args>]*hh" and returns the values of its OK reply.
  std::vector<std::string> request(const std::string& cmd, const std::string& args = {}) {
    const std::string body = "NCSDK," + cmd + (args.empty() ? "" : "," + args);
    const std::string what = args.empty() ? cmd : cmd + "," + args;
    if (fd < 0) throw DeviceError(name, what + ": not connected (call connect() first)");
    const auto deadline = Clock::now() + std::chrono::milliseconds(cfg.request_timeout_ms);
    send_all(what, formats::nmea_frame(body), deadline);
    const std::string line = read_line(what, deadline);

    const formats::Checked c = formats::check_nmea(line);
    switch (c.error) {
      case formats::ParseError::None: break;
      case formats::ParseError::BadChecksum: throw DeviceError(name, what + ": reply with a bad checksum " + quoted(line));
      case formats::ParseError::NoChecksum: throw DeviceError(name, what + ": reply without a checksum " + quoted(line));
      default: throw DeviceError(name, what + ": reply is not an NMEA line " + quoted(line));
    }
    const auto f = split(c.body);
    if (f[0] != "NCSDK") throw DeviceError(name, what + ": reply is not an $NCSDK reply " + quoted(line));
    if (f.size() < 3 || (f[1] != "OK" && f[1] != "ERR"))
      throw DeviceError(name, what + ": reply is neither OK nor ERR " + quoted(line));
    if (f[2] != cmd)
      fail_closed(what + ": reply for another command (" + std::string(f[2]) + ") " + quoted(line) +
                  "; link closed, connect again");
    if (f[1] == "ERR") {
      std::string msg;
      for (std::size_t i = 3; i < f.size(); ++i) msg += (i > 3 ? "," : "") + std::string(f[i]);
      throw DeviceError(name, what + " refused by the terminal: " + (msg.empty() ? "(no message)" : msg));
    }
    return {f.begin() + 3, f.end()};
  }

  [[noreturn]] void bad_reply(const std::string& what, const std::vector<std::string>& v, const std::string& why) {
    std::string line = "OK," + what.substr(0, what.find(','));
    for (const auto& s : v) line += "," + s;
    throw DeviceError(name, what + ": unexpected reply (" + why + ") " + quoted(line));
  }
};

TerminalControl::TerminalControl(TerminalControlConfig cfg) : impl_(std::make_unique<Impl>(std::move(cfg))) {}

TerminalControl::~TerminalControl() { close(); }

std::string TerminalControl::name() const { return impl_->name; }

bool TerminalControl::connected() const { return impl_->fd >= 0; }

void TerminalControl::close() noexcept { impl_->drop(); }

void TerminalControl::connect() {
  auto& d = *impl_;
  if (d.fd >= 0) return;
  if (d.cfg.port <= 0 || d.cfg.port > 65535) throw DeviceError(d.name, "cannot connect (port must be within 1…65535)");
  if (d.cfg.connect_timeout_ms <= 0) throw DeviceError(d.name, "cannot connect (connect timeout must be > 0 ms)");
  if (d.cfg.request_timeout_ms <= 0) throw DeviceError(d.name, "cannot connect (request timeout must be > 0 ms)");
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  const int gai = ::getaddrinfo(d.cfg.host.c_str(), std::to_string(d.cfg.port).c_str(), &hints, &res);
  if (gai != 0) throw DeviceError(d.name, "cannot connect (cannot resolve '" + d.cfg.host + "': " + ::gai_strerror(gai) + ")");
  const auto deadline = Clock::now() + std::chrono::milliseconds(d.cfg.connect_timeout_ms);
  int err = EHOSTUNREACH;
  for (const addrinfo* ai = res; ai != nullptr && d.fd < 0; ai = ai->ai_next) {
    err = d.try_connect(*ai, deadline);
    if (err == ETIMEDOUT) break;
  }
  ::freeaddrinfo(res);
  if (d.fd < 0) {
    if (err == ETIMEDOUT)
      throw DeviceError(d.name, "cannot connect (no answer within " + std::to_string(d.cfg.connect_timeout_ms) + " ms)");
    throw DeviceError(d.name, std::string("cannot connect (") + std::strerror(err) + ")");
  }
  d.rx.clear();
}

TerminalIdentity TerminalControl::identify() {
  auto& d = *impl_;
  const auto v = d.request("IDN");
  if (v.size() != 4) d.bad_reply("IDN", v, "4 values expected: vendor, model, serial, firmware");
  return {v[0], v[1], v[2], v[3]};
}

void TerminalControl::select_imu(ImuSource source) {
  auto& d = *impl_;
  const std::string arg(to_string(source));
  const auto v = d.request("IMU", arg);
  if (v.size() != 1 || v[0] != arg) d.bad_reply("IMU," + arg, v, "the terminal must confirm " + arg);
}

void TerminalControl::set_output(OutputFormat format, double rate_hz) {
  auto& d = *impl_;
  const std::string fmt(to_string(format));
  const double lo = min_output_rate_hz(format), hi = max_output_rate_hz(format);
  if (!(rate_hz >= lo && rate_hz <= hi))  // NaN too
    throw DeviceError(d.name, "OUTPUT," + fmt + ": rate " + (std::isnan(rate_hz) ? std::string("(not a number)") : rate_text(rate_hz)) +
                                  " Hz is outside the " + fmt + " limits " + rate_text(lo) + "…" + rate_text(hi) +
                                  " Hz (not sent)");
  const std::string args = fmt + "," + rate_text(rate_hz);
  const auto v = d.request("OUTPUT", args);
  if (v.size() != 2 || v[0] != fmt) d.bad_reply("OUTPUT," + args, v, "the terminal must confirm " + args);
  const auto r = rate_from(v[1]);
  if (!r || !same_rate(*r, rate_hz)) d.bad_reply("OUTPUT," + args, v, "the terminal must confirm " + args);
}

TerminalControlStatus TerminalControl::status() {
  auto& d = *impl_;
  const auto v = d.request("STATUS");
  if (v.size() != 5) d.bad_reply("STATUS", v, "5 values expected: imu, format, rate, nav, sentences sent");
  TerminalControlStatus s;
  const auto imu = imu_source_from(v[0]);
  if (!imu) d.bad_reply("STATUS", v, "imu '" + v[0] + "' is not INTERNAL or EXTERNAL");
  const auto fmt = output_format_from(v[1]);
  if (!fmt) d.bad_reply("STATUS", v, "format '" + v[1] + "' is not GTIMU, GPFPD or INSPVAXA");
  const auto rate = rate_from(v[2]);
  if (!rate || *rate < 0.0) d.bad_reply("STATUS", v, "rate '" + v[2] + "' is not a rate in Hz");
  const auto nav = nav_state_from(v[3]);
  if (!nav) d.bad_reply("STATUS", v, "nav '" + v[3] + "' is not INERTIAL, GNSS, RTK or ALIGNING");
  std::uint64_t sent = 0;
  const auto r = std::from_chars(v[4].data(), v[4].data() + v[4].size(), sent);
  if (v[4].empty() || r.ec != std::errc() || r.ptr != v[4].data() + v[4].size())
    d.bad_reply("STATUS", v, "sentences sent '" + v[4] + "' is not a count");
  s.imu = *imu;
  s.format = *fmt;
  s.rate_hz = *rate;
  s.nav = *nav;
  s.sentences_sent = sent;
  return s;
}

void TerminalControl::reset_navigation() {
  auto& d = *impl_;
  const auto v = d.request("RESET");
  if (!v.empty()) d.bad_reply("RESET", v, "no values expected");
}

}  // namespace navcal::drivers
