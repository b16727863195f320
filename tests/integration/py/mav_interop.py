"""pymavlink side of the MAVLink interop test (tests/integration/mav.rs).

decode FILE   read MAVLink 2 frames written by cinedome-mav, print one JSON object per
              decoded message (with its header) and a final {"bad": N} line counting
              bytes/frames pymavlink rejected.
encode        print, as hex, one line per frame built by pymavlink: the frames a PX4
              autopilot would send us, and a SET_POSITION_TARGET_LOCAL_NED like ours.
"""

import json
import math
import sys

from pymavlink.dialects.v20 import ardupilotmega as mavlink2


def decode(path):
    data = open(path, "rb").read()
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    bad = 0
    for i in range(len(data)):
        try:
            m = mav.parse_char(data[i : i + 1])
        except mavlink2.MAVError:
            bad += 1
            continue
        if m is None:
            continue
        if m.get_type() == "BAD_DATA":
            bad += 1
            continue
        d = m.to_dict()
        d["_sysid"] = m.get_srcSystem()
        d["_compid"] = m.get_srcComponent()
        d["_crc_ok"] = m.get_crc() is not None
        # NaN is not JSON: spell it out.
        for k, v in list(d.items()):
            if isinstance(v, float) and math.isnan(v):
                d[k] = "nan"
        print(json.dumps(d))
    print(json.dumps({"bad": bad}))


def encode():
    px4 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [
        px4.heartbeat_encode(
            mavlink2.MAV_TYPE_QUADROTOR,
            mavlink2.MAV_AUTOPILOT_PX4,
            mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED,
            (6 << 16),  # PX4 OFFBOARD
            mavlink2.MAV_STATE_ACTIVE,
        ),
        px4.command_ack_encode(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, mavlink2.MAV_RESULT_ACCEPTED),
        px4.local_position_ned_encode(1234, 1.5, -2.0, -10.0, 0.25, 0.5, -0.75),
        px4.global_position_int_encode(1234, 473977420, 85455940, 498000, 10000, 25, 50, -75, 9000),
        px4.attitude_encode(1234, 0.1, -0.2, 1.0, 0.0, 0.0, 0.0),
        px4.set_position_target_local_ned_encode(
            0, 1, 1, mavlink2.MAV_FRAME_LOCAL_NED, 0x09C7,
            0, 0, 0, 2.0, 1.0, -0.5, 0, 0, 0, 0.0, 0,
        ),
    ]
    for f in frames:
        print(f.pack(px4).hex())


if __name__ == "__main__":
    if len(sys.argv) >= 3 and sys.argv[1] == "decode":
        decode(sys.argv[2])
    elif len(sys.argv) == 2 and sys.argv[1] == "encode":
        encode()
    else:
        sys.exit("usage: mav_interop.py decode FILE | encode")
