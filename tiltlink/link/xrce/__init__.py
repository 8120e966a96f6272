"""The XRCE-DDS link: tiltlink as the agent of PX4's uXRCE-DDS client. ``session`` (one client session as a pure
object), ``agent`` (the UDP socket and the topics PX4 announced), ``topics`` (names and layouts per PX4
version), ``endpoint`` (the ``xrce:udp:HOST:PORT`` URL), ``vehicle`` (``XrceLink``, the bridge's link)."""
