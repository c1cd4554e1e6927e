#pragma once
// The driver side of the terminal's SDK control link (§7.2.5.1 c): a TCP port of
// its own on the terminal, separate from the output stream, through which the
// station selects the IMU the terminal navigates with (its own, or the
// simulator's external IMU input), sets the output format and rate, reads the
// terminal's status and restarts its navigation filter.
//
// Protocol: ASCII lines ending "\r\n", NMEA-framed with the XOR checksum.
//   request  $NCSDK,<CMD>[,<arg>…]*hh
//   reply    $NCSDK,OK,<CMD>[,<value>…]*hh  |  $NCSDK,ERR,<CMD>,<message>*hh
// one reply per request, in order; lines over 256 bytes are refused.
// Commands: IDN; IMU,INTERNAL|EXTERNAL; OUTPUT,<GTIMU|GPFPD|INSPVAXA>,<rate_hz>;
// STATUS; RESET.
//
// Sockets kept out of this header (POSIX, behind pimpl). Not thread-safe: one
// caller at a time (a station's procedure).
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

namespace navcal::drivers {

struct TerminalControlConfig {
  std::string host = "127.0.0.1";
  int port = 0;                   ///< the terminal's SDK control port (1…65535)
  int connect_timeout_ms = 2000;  ///< > 0
  int request_timeout_ms = 2000;  ///< per request, from sending it to its whole reply line; > 0
};

/// The IMU the terminal navigates with.
enum class ImuSource : std::uint8_t {
  Internal,  ///< its own
  External,  ///< the external IMU input (the simulator's IMU data)
};

/// What the terminal outputs on its stream port.
enum class OutputFormat : std::uint8_t {
  Gtimu,     ///< $GTIMU raw IMU data, 1–2000 Hz
  Gpfpd,     ///< $GPFPD navigation solution, 1–200 Hz
  Inspvaxa,  ///< NovAtel #INSPVAXA navigation solution, 1–200 Hz
};

/// The terminal's navigation state as STATUS reports it.
enum class TerminalNavState : std::uint8_t { Inertial, Gnss, Rtk, Aligning };

/// Protocol words: "INTERNAL", "GTIMU", "RTK", …
std::string_view to_string(ImuSource s);
std::string_view to_string(OutputFormat f);
std::string_view to_string(TerminalNavState s);

/// Output rate limits of the protocol [Hz]: 1 for every format; 2000 for
/// GTIMU, 200 for GPFPD and INSPVAXA.
double min_output_rate_hz(OutputFormat f);
double max_output_rate_hz(OutputFormat f);

struct TerminalIdentity {
  std::string vendor, model, serial, firmware;
};

struct TerminalControlStatus {
  ImuSource imu = ImuSource::Internal;
  OutputFormat format = OutputFormat::Gtimu;
  double rate_hz = 0.0;
  TerminalNavState nav = TerminalNavState::Aligning;
  std::uint64_t sentences_sent = 0;  ///< output sentences the terminal has sent
};

/// Every call throws DeviceError (device = name()) naming the command when:
/// the link is not connected; no whole reply line arrives within
/// request_timeout_ms; the terminal hangs up; the reply has a bad or missing
/// checksum, is too long, is not an $NCSDK reply, or answers another command;
/// the reply is ERR (the terminal's message is carried); or its values are not
/// what the command returns. After a timeout, a hang-up or a reply that does
/// not belong to the request the link is closed — a late reply could
/// otherwise be taken for the next request's — and connect() must be called
/// again; after an ERR or a damaged reply (one line for one request: still in
/// step) it stays usable.
class TerminalControl {
 public:
  explicit TerminalControl(TerminalControlConfig cfg);
  ~TerminalControl();
  TerminalControl(const TerminalControl&) = delete;
  TerminalControl& operator=(const TerminalControl&) = delete;

  /// "terminal control <host>:<port>".
  std::string name() const;
  /// Connects (no-op when connected). DeviceError when refused, unresolvable
  /// or not answered within connect_timeout_ms, or for a bad port/timeout.
  void connect();
  bool connected() const;
  /// Closes the connection (the terminal keeps its settings).
  void close() noexcept;

  /// IDN.
  TerminalIdentity identify();
  /// IMU,INTERNAL | IMU,EXTERNAL; checks that the reply confirms `source`.
  void select_imu(ImuSource source);
  /// OUTPUT,<format>,<rate_hz>. `rate_hz` must be finite and within the
  /// format's limits (checked here before anything is sent: DeviceError naming
  /// the limit); checks that the reply confirms both.
  void set_output(OutputFormat format, double rate_hz);
  /// STATUS.
  TerminalControlStatus status();
  /// RESET: restarts the terminal's navigation filter (it re-aligns).
  void reset_navigation();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace navcal::drivers
