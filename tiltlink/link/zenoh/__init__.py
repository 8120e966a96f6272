"""The Zenoh link to PX4's uORB bridge: ``session`` (client of a router, or that router), ``vehicle``
(``ZenohLink``: discovery from liveliness tokens, uORB samples in and out). The formats are tiltlink.wire's; the
uORB telemetry, set points and commands are shared with the XRCE-DDS link (tiltlink.link.uorb_*)."""
