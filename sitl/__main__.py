"""``python -m sitl sim|autopilot ...``: the built-in SITL's two roles."""

from __future__ import annotations

import sys


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    usage = "usage: python -m sitl {sim,autopilot} [options]  (python -m sitl ROLE --help for options)"
    if not args or args[0] in ("-h", "--help"):
        print(usage)
        return 0 if args else 2
    role, rest = args[0], args[1:]
    if role == "sim":
        from sitl.sim import main as role_main
    elif role == "autopilot":
        from sitl.autopilot.server import main as role_main
    else:
        print(f"unknown role {role!r}\n{usage}", file=sys.stderr)
        return 2
    return role_main(rest)


if __name__ == "__main__":
    sys.exit(main())
