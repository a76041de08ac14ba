"""``passkit schema path | show [NAME]...``: where passkit's USD schema plugin is, and what its schemas declare."""

from __future__ import annotations

from passkit.schema import PLUGIN_DIR
from passkit.schema.reference import text


def add_parser(sub) -> None:
    s = sub.add_parser("schema", help="passkit's USD API schemas: 'schema path' (for PXR_PLUGINPATH_NAME), 'schema show [NAME]'",
                       description="passkit's USD API schemas (docs/attributes.md section 1)")
    actions = s.add_subparsers(dest="schema_action", metavar="ACTION", required=True, parser_class=type(s))
    actions.add_parser("path", help="print the schema plugin folder: PXR_PLUGINPATH_NAME=$(passkit schema path) lets other USD tools load the schemas")
    show = actions.add_parser("show", help="print each schema's properties with types, fallbacks, ranges and documentation")
    show.add_argument("names", nargs="*", metavar="NAME", help="only these schemas (e.g. PasskitLightAPI)")


def command(args) -> int:
    if args.schema_action == "path":
        print(PLUGIN_DIR)
    else:
        print(text(args.names), end="")
    return 0
