"""`drake-dcm`: simulate | scenarios | robots | config | sweep | diagnose | bench |
controller | robot-sim | plot-log | compare-logs.

User errors (bad scenario, bad option, unreadable file) print one line
``drake-dcm: error: ...`` on stderr and exit with status 2, without a traceback.
"""
from __future__ import annotations

import argparse
import sys

from drake_dcm.errors import UserError


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise UserError(message)


def parser() -> argparse.ArgumentParser:
    from drake_dcm.apps import (bench, compare_logs, diagnose, lcm_commands, robots, scenarios,
                                simulate, sweep)
    p = _Parser(prog="drake-dcm", description=" ".join(__doc__.split("\n\n")[0].split()))
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for app in (scenarios, robots, simulate, sweep, diagnose, compare_logs, bench):
        app.add_parser(sub)
    lcm_commands.add_lcm_parsers(sub)
    return p


def main(argv=None) -> int:
    try:
        args = parser().parse_args(argv)
        return args.func(args)
    except UserError as e:
        print(f"drake-dcm: error: {str(e).splitlines()[0] if str(e) else type(e).__name__}",
              file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into head & co.
        return 0
    except KeyboardInterrupt:
        print("drake-dcm: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
