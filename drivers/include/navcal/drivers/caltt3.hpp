#pragma once
// The CALTT-3 Modbus register map (DESIGN.md "Devices"), shared by the driver
// and the emulator, and the float/int register conversions (own code: libmodbus
// 3.1.6's modbus_get_float_abcd has a byte-order bug).
#include <cstdint>

namespace navcal::drivers::caltt3 {

inline constexpr std::uint16_t kMapVersion = 3;

// Holding registers, global.
inline constexpr int HR_GLOBAL_CMD = 0, HR_CMD_SEQ = 1, HR_HEARTBEAT_IN = 2, HR_WATCHDOG_MS = 3, HR_WATCHDOG_ACTION = 4;
enum GlobalCmd : std::uint16_t { InterlockClose = 1, InterlockOpen = 2, StopAll = 3, SoftEStop = 4, ResetFaults = 5 };
// Holding registers, per axis n = 1 inner, 2 middle, 3 outer at base 100·n.
inline constexpr int axis_base(int n) { return 100 * n; }
inline constexpr int HR_POS_SETPOINT = 0, HR_RATE_SETPOINT = 2, HR_ACCEL_LIMIT = 4, HR_RATE_LIMIT = 6;  // f32, 2 regs each
inline constexpr int HR_MODE_REQ = 8, HR_AXIS_CMD = 10;
enum AxisCmd : std::uint16_t { Enable = 1, Disable = 2, Stop = 3, Go = 4, Home = 5, ResetFault = 6 };
inline constexpr int HR_SOFT_LIMIT_LO = 20, HR_SOFT_LIMIT_HI = 22, HR_IN_POSITION_WINDOW = 24, HR_AT_RATE_WINDOW = 26;  // f32
inline constexpr int kHoldingRegisterCount = 400;

// Input registers, global.
inline constexpr int IR_MAP_VERSION = 0, IR_DEVICE_STATE = 1, IR_GLOBAL_STATUS = 2, IR_GLOBAL_FAULT = 3,
                     IR_CMD_ACK_SEQ = 4, IR_CMD_RESULT = 5, IR_HEARTBEAT_OUT = 6, IR_CYCLE_COUNT = 7 /*u32*/, IR_NUM_AXES = 9;
enum GlobalStatusBit : std::uint16_t { InterlockClosed = 1u << 0, EStopActive = 1u << 1, WatchdogTripped = 1u << 2, RemoteEnabled = 1u << 3 };
enum CmdResult : std::uint16_t { Ok = 0, Rejected = 1, NotReady = 2, LimitExceeded = 3, Faulted = 4, BadCommand = 5 };
// Input registers, per axis at base 100·n.
inline constexpr int IR_MODE_ACT = 0, IR_AXIS_STATUS = 1, IR_FAULT_CODE = 2;
inline constexpr int IR_ACT_POSITION = 4, IR_ACT_RATE = 6, IR_ACT_ACCEL = 8, IR_POSITION_ERROR = 10;  // f32, degrees and °/s
inline constexpr int IR_POSITION_UDEG = 12 /*i32 µ° within the turn*/, IR_POSITION_TURNS = 14 /*i32*/;
enum AxisStatusBit : std::uint16_t { Enabled = 1u << 0, Moving = 1u << 1, InPosition = 1u << 2, AtRate = 1u << 3, Homed = 1u << 4, Fault = 1u << 5, SoftLimit = 1u << 6 };
enum FaultCode : std::uint16_t { NoFault = 0, Watchdog = 1, EStop = 2, SoftLimitHit = 3, OverRate = 4, Servo = 5 };
inline constexpr int kInputRegisterCount = 400;

// Angles on the wire are degrees and °/s (edge units of the map).

/// Order of the four bytes A (most significant) … D of a 32-bit value in two registers.
enum class WordOrder { ABCD, CDAB, BADC, DCBA };

void encode_f32(float v, WordOrder o, std::uint16_t out[2]);
float decode_f32(const std::uint16_t in[2], WordOrder o);
void encode_i32(std::int32_t v, WordOrder o, std::uint16_t out[2]);
std::int32_t decode_i32(const std::uint16_t in[2], WordOrder o);
void encode_u32(std::uint32_t v, WordOrder o, std::uint16_t out[2]);
std::uint32_t decode_u32(const std::uint16_t in[2], WordOrder o);

}  // namespace navcal::drivers::caltt3
