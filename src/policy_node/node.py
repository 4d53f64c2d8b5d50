"""ROS 2 adapter for policy_node (not built yet)."""

import sys


def main(args=None) -> int:
    from dsgnav.msgcheck import ensure_messages

    ensure_messages("dsgnav-policy")
    print("dsgnav-policy: not built yet", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
