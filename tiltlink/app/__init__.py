"""The command line (``tiltlink``): ``cli`` (the commands and their options), ``flight`` (run), ``demo``,
``experiment``, ``probe``, ``px4_params`` (restore), signal handling and console output. A thin shell: every
decision it prints is made in the layers below."""
