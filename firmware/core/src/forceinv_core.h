// forceinv firmware core: everything the two ESP32 sketches and the host twin share.
// Portable C++17, standard library only; time is always passed in (milliseconds), the core
// never reads a clock. See docs/firmware.md and docs/protocol.md.
#pragma once

#include "fw_command.h"
#include "fw_control.h"
#include "fw_crc.h"
#include "fw_datagram.h"
#include "fw_joystick.h"
#include "fw_nodes.h"
#include "fw_sha256.h"
#include "fw_telemetry.h"
