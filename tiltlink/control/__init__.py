"""The pure core, in the paper's frames (inertial z up, thrust along body +z): quaternions (``quat``), the attitude
error split (``attitude_error``), the laws (``laws``: eq. 21–23 and the conventional 35), rotor geometry and the
prioritized allocation (``geometry``, ``allocation``: eq. 41–47), the position loop (``position``: eq. 48–52),
references and missions, and ``controller`` composing them. No sockets, no clocks, no globals."""
