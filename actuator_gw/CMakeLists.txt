# actuator_gw: the CAN side of the testbench (README, "CAN protocol, actuator gateway and cylinder simulator").
#   hil_can_codec      protocol frames, encoding/decoding, device state machine (pure, no sockets)
hil_add_library(hil_can_codec SOURCES can_codec.cpp device_state_machine.cpp)
