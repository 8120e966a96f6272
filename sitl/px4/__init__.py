"""The PX4-like pieces the autopilot role runs, pure and socket-free: :mod:`~sitl.px4.modes` (flight modes as
MAVLink shows them and the commander's arming/mode/failsafe state machine), :mod:`~sitl.px4.control` (attitude
P, rate PID, position hold) and :mod:`~sitl.px4.mixer` (v1.13 normalized mixing with sequential desaturation)."""
