"""The one exception the XRCE codec raises for bad input."""

from __future__ import annotations


class XrceError(ValueError):
    """A datagram or submessage that cannot be what DDS-XRCE 1.0 says: truncated, a length past the end, an
    unknown discriminator, a field out of range. The message says which field and what was seen, so a caller can
    log it in one line and count it; decoding never raises anything else (no IndexError, struct.error, ...)."""
