"""PX4's semantics that need no transport: its normalized torque/thrust units, the vehicle as its parameters
describe it, set-point conventions, and the offboard handshake as a pure state machine over a command channel.
Links (MAVLink, Zenoh, XRCE-DDS) implement the channel; this package never opens a socket or reads a clock.
"""
