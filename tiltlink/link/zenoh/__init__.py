"""The Zenoh vehicle link to PX4's uORB bridge: CDR codec, message layouts, discovery, session, telemetry and
``ZenohLink``. Imports ``zenoh`` (eclipse-zenoh) only here."""
