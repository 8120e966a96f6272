"""The XRCE link: tiltlink as the DDS-XRCE agent of PX4's uXRCE-DDS client (``session``: one client session as a
pure object; the socket shell and the vehicle link build on it)."""
