"""``tiltlink review`` and ``replay``: a recorded flight's numbers in one streamed pass (``summary``, ``streams``),
the report and plots, ``replay`` (the controller re-run on the log, bit for bit), and PX4's ULog beside ours
(``px4log``, ``px4plot``). Reads only what the log says (its schemas), not the recorder's internals."""
