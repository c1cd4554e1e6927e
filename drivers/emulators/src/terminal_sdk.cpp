#include "navcal/drivers/emulators/terminal_sdk.hpp"

#include <charconv>
#include <cmath>

#include "navcal/drivers/formats/nmea.hpp"

namespace navcal::drivers::emulators {

std::string_view to_string(TerminalImuSource s) { return s == TerminalImuSource::External ? "EXTERNAL" : "INTERNAL"; }

std::string_view to_string(TerminalOutputFormat f) {
  switch (f) {
    case TerminalOutputFormat::Gpfpd: return "GPFPD";
    case TerminalOutputFormat::Inspvaxa: return "INSPVAXA";
    case TerminalOutputFormat::Gtimu: break;
  }
  return "GTIMU";
}

std::optional<TerminalImuSource> parse_imu_source(std::string_view s) {
  if (s == "INTERNAL") return TerminalImuSource::Internal;
  if (s == "EXTERNAL") return TerminalImuSource::External;
  return std::nullopt;
}

std::optional<TerminalOutputFormat> parse_output_format(std::string_view s) {
  if (s == "GTIMU") return TerminalOutputFormat::Gtimu;
  if (s == "GPFPD") return TerminalOutputFormat::Gpfpd;
  if (s == "INSPVAXA") return TerminalOutputFormat::Inspvaxa;
  return std::nullopt;
}

double max_output_rate_hz(TerminalOutputFormat f) { return f == TerminalOutputFormat::Gtimu ? 2000.0 : 200.0; }

std::string sdk_number(double v) {
  char buf[32];
  const auto [p, ec] = std::to_chars(buf, buf + sizeof buf, v);
  return ec == std::errc() ? std::string(buf, p) : std::string("0");
}

std::string sdk_ok(std::string_view cmd, const std::vector<std::string>& values) {
  std::string body = "NCSDK,OK,";
  body.append(cmd);
  for (const auto& v : values) {
    body.push_back(',');
    body.append(v);
  }
  return formats::nmea_frame(body);
}

std::string sdk_err(std::string_view cmd, std::string_view message) {
  std::string body = "NCSDK,ERR,";
  body.append(cmd);
  body.push_back(',');
  for (const char c : message) body.push_back(c == ',' ? ';' : c == '*' ? '.' : c);
  return formats::nmea_frame(body);
}

namespace {

std::vector<std::string_view> split_fields(std::string_view body) {
  std::vector<std::string_view> out;
  std::size_t start = 0;
  while (true) {
    const auto comma = body.find(',', start);
    out.push_back(body.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return out;
}

/// The command word as it may appear in a reply: upper-case letters, digits and
/// '_' only (whatever else a client sent is not echoed back).
std::string reply_word(std::string_view w) {
  std::string out;
  for (const char c : w.substr(0, 16))
    if ((c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '_') out.push_back(c);
  return out.empty() ? std::string("UNKNOWN") : out;
}

SdkParsed err(std::string_view cmd, std::string_view msg) { return {std::nullopt, sdk_err(reply_word(cmd), msg)}; }

}  // namespace

SdkParsed parse_sdk_request(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  if (line.size() > kSdkMaxLine) return err("UNKNOWN", "line longer than " + std::to_string(kSdkMaxLine) + " bytes");
  const formats::Checked c = formats::check_nmea(line);
  // The command word, for the reply, even when the frame is bad.
  std::string_view guess;
  {
    std::string_view b = line;
    if (!b.empty() && b.front() == '$') b.remove_prefix(1);
    const auto star = b.rfind('*');
    if (star != std::string_view::npos) b = b.substr(0, star);
    const auto f = split_fields(b);
    if (f.size() > 1) guess = f[1];
  }
  switch (c.error) {
    case formats::ParseError::None: break;
    case formats::ParseError::NoStart: return err(guess, "request must start with $NCSDK");
    case formats::ParseError::NoChecksum: return err(guess, "request has no checksum");
    case formats::ParseError::BadChecksum: return err(guess, "bad checksum");
    default: return err(guess, "malformed request");
  }
  const auto f = split_fields(c.body);
  if (f[0] != "NCSDK") return err(guess, "request must start with $NCSDK (got $" + reply_word(f[0]) + ")");
  if (f.size() < 2 || f[1].empty()) return err("UNKNOWN", "missing command");
  const std::string_view cmd = f[1];
  const std::size_t args = f.size() - 2;
  const auto arg_count = [&](std::size_t want) {
    return err(cmd, std::string(cmd) + " takes " + std::to_string(want) + " argument" + (want == 1 ? "" : "s") + "; got " +
                        std::to_string(args));
  };
  SdkRequest r;
  if (cmd == "IDN" || cmd == "STATUS" || cmd == "RESET") {
    if (args != 0) return arg_count(0);
    r.command = cmd == "IDN" ? SdkCommand::Idn : cmd == "STATUS" ? SdkCommand::Status : SdkCommand::Reset;
    return {r, {}};
  }
  if (cmd == "IMU") {
    if (args != 1) return arg_count(1);
    const auto s = parse_imu_source(f[2]);
    if (!s) return err(cmd, "IMU source must be INTERNAL or EXTERNAL");
    r.command = SdkCommand::Imu;
    r.source = *s;
    return {r, {}};
  }
  if (cmd == "OUTPUT") {
    if (args != 2) return arg_count(2);
    const auto fmt = parse_output_format(f[2]);
    if (!fmt) return err(cmd, "output format must be GTIMU or GPFPD or INSPVAXA");
    double rate = 0.0;
    const std::string_view rs = f[3];
    const auto [p, ec] = std::from_chars(rs.data(), rs.data() + rs.size(), rate);
    if (rs.empty() || ec != std::errc() || p != rs.data() + rs.size() || !std::isfinite(rate))
      return err(cmd, "rate must be a number in Hz");
    const double hi = max_output_rate_hz(*fmt);
    if (!(rate >= kMinOutputRateHz && rate <= hi))
      return err(cmd, "rate " + sdk_number(rate) + " Hz is outside the " + std::string(to_string(*fmt)) + " limits 1 to " +
                          sdk_number(hi) + " Hz");
    r.command = SdkCommand::Output;
    r.format = *fmt;
    r.rate_hz = rate;
    return {r, {}};
  }
  return err(cmd, "unknown command (expected IDN or IMU or OUTPUT or STATUS or RESET)");
}

}  // namespace navcal::drivers::emulators
