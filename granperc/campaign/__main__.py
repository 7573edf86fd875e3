"""``python3 -m granperc.campaign ACTION ...``: the ``granperc campaign`` command on its own.

The same parser (:func:`granperc.campaign.command.add_parser`) and the same
error handling as ``granperc.cli.main``: bad input is one line and exit 2.
"""

import sys


def main(argv=None):
    from .. import cli as gcli
    from ..errors import GranpercError
    from .command import add_parser

    p = gcli._Parser(prog="granperc")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=gcli._Parser)
    add_parser(sub, gcli._Options)
    args = p.parse_args(["campaign"] + list(sys.argv[1:] if argv is None else argv))
    args.prog = "granperc campaign" + (f" {args.campaign_command}" if getattr(args, "campaign_command", None) else "")
    try:
        return args.func(args)
    except (GranpercError, OSError) as exc:
        sys.stderr.write(f"{args.prog}: error: {gcli._one_line(exc)}\n")
        return gcli.EXIT_BAD_INPUT
    except KeyboardInterrupt:
        sys.stderr.write(f"{args.prog}: interrupted\n")
        return 130


if __name__ == "__main__":
    sys.exit(main())
