"""Check tiltlink.wire.uorb's field lists against a clone of PX4's message package, PX4/px4_msgs.

    git clone https://github.com/PX4/px4_msgs && python -m tools.check_uorb px4_msgs

For every carried PX4 version, every message's fields and MESSAGE_VERSION are compared with
``git show <ref>:msg/<Message>.msg``; exit 1 and one line per difference if any. Refresh :data:`REFS` and the
data modules together when PX4 releases.
"""

from __future__ import annotations

import re
import subprocess
import sys

from tiltlink.wire import uorb
from tiltlink.wire.cdr import parse_fields

REFS = {"v1.14": "v1.14.0", "v1.15": "v1.15.4", "v1.16": "v1.16.2", "v1.17": "v1.17.0", "main": "81c519a"}
"""PX4 version -> the px4_msgs ref its layouts came from (see tiltlink.wire.uorb.SOURCES)."""
_VERSION = re.compile(r"^\s*uint32\s+MESSAGE_VERSION\s*=\s*(\d+)", re.M)


def differences(repo: str) -> list[str]:
    """One line per (PX4 version, message) whose carried fields or version differ from the .msg text."""
    out: list[str] = []
    for px4, ref in REFS.items():
        for message in uorb.MESSAGES:
            show = ["git", "-C", repo, "show", f"{ref}:msg/{message}.msg"]
            text = subprocess.run(show, capture_output=True, text=True, check=True).stdout
            m = _VERSION.search(text)
            if uorb.layout(message, px4).fields != parse_fields(text):
                out.append(f"{px4} ({ref}) {message}: fields differ")
            if uorb.message_version(message, px4) != (int(m.group(1)) if m else 0):
                out.append(f"{px4} ({ref}) {message}: MESSAGE_VERSION differs")
    return out


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print(__doc__.strip().splitlines()[2].strip(), file=sys.stderr)
        return 2
    found = differences(argv[0])
    print("\n".join(found) or f"all {len(REFS) * len(uorb.MESSAGES)} layouts match")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
