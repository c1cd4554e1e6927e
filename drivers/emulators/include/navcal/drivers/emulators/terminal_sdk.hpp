#pragma once
// The virtual terminal's SDK control protocol (its own TCP port, separate from
// the output stream): ASCII lines ending "\r\n", NMEA-framed with the XOR
// checksum of nmea.hpp.
//   request  $NCSDK,<CMD>[,<arg>…]*hh
//   reply    $NCSDK,OK,<CMD>[,<value>…]*hh   or   $NCSDK,ERR,<CMD>,<message>*hh
// (messages hold no ',' or '*'). One reply per request, in order; after an
// error the connection stays open. Commands:
//   IDN                              → OK,IDN,<vendor>,<model>,<serial>,<firmware>
//   IMU,INTERNAL | IMU,EXTERNAL      → OK,IMU,<source>   (the IMU the terminal navigates with)
//   OUTPUT,<GTIMU|GPFPD|INSPVAXA>,<rate_hz>  → OK,OUTPUT,<format>,<rate>
//                                      (GTIMU 1–2000 Hz, GPFPD and INSPVAXA 1–200 Hz)
//   STATUS                           → OK,STATUS,<imu>,<format>,<rate_hz>,<ALIGNING|INERTIAL|GNSS|RTK>,<sentences sent>
//   RESET                            → OK,RESET   (navigation restarts with a new alignment)
// Lines longer than kSdkMaxLine bytes are refused with an ERR and skipped.
// This header holds the parsing and formatting (no sockets).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace navcal::drivers::emulators {

enum class TerminalImuSource : std::uint8_t {
  Internal,  ///< the terminal's own IMU
  External,  ///< the external IMU input (the simulator's IMU, §7.2.5.1 c)
};
enum class TerminalOutputFormat : std::uint8_t { Gtimu, Gpfpd, Inspvaxa };

std::string_view to_string(TerminalImuSource s);     ///< "INTERNAL", "EXTERNAL"
std::string_view to_string(TerminalOutputFormat f);  ///< "GTIMU", "GPFPD", "INSPVAXA"
std::optional<TerminalImuSource> parse_imu_source(std::string_view s);
std::optional<TerminalOutputFormat> parse_output_format(std::string_view s);
/// Highest output rate of a format [Hz]: 2000 for GTIMU, 200 for the navigation formats.
double max_output_rate_hz(TerminalOutputFormat f);
inline constexpr double kMinOutputRateHz = 1.0;

inline constexpr std::size_t kSdkMaxLine = 256;  ///< bytes, terminator excluded

enum class SdkCommand : std::uint8_t { Idn, Imu, Output, Status, Reset };

struct SdkRequest {
  SdkCommand command = SdkCommand::Idn;
  TerminalImuSource source = TerminalImuSource::Internal;  ///< IMU
  TerminalOutputFormat format = TerminalOutputFormat::Gtimu;  ///< OUTPUT
  double rate_hz = 0.0;                                     ///< OUTPUT
};

/// A request line (terminator optional), or the ERR reply to send for it.
struct SdkParsed {
  std::optional<SdkRequest> request;
  std::string error_reply;  ///< the framed ERR line when request is empty
};
SdkParsed parse_sdk_request(std::string_view line);

/// "$NCSDK,OK,<cmd>[,<v>…]*hh\r\n".
std::string sdk_ok(std::string_view cmd, const std::vector<std::string>& values = {});
/// "$NCSDK,ERR,<cmd>,<message>*hh\r\n"; ',' and '*' in the message become ';' and '.'.
std::string sdk_err(std::string_view cmd, std::string_view message);
/// Shortest text of a rate that reads back the same ("50", "12.5").
std::string sdk_number(double v);

}  // namespace navcal::drivers::emulators
